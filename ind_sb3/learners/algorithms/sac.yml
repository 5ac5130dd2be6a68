# ind_sb3's SAC defaults (Stable-Baselines3's SAC, continuous actions), as data (rl-baselines3-zoo's
# hyperparams/<algo>.yml): `default` applies everywhere; a section named after a scenario
# (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids. An experiment's `hyperparams.sac`
# is merged over both (`policy_kwargs` key by key), and a run folder records the result.
#
# The replay settings of dqn.yml (highway-env's short horizon gamma 0.8, a 15,000-transition buffer, 200 warm-up
# steps of uniform random actions, one gradient step per env step), so ISAC and IDQN differ in the learner only.
# Learning rate and Polyak coefficient are SB3's (the SAC paper's 3e-4 and 0.005); minibatches of 64 rather than
# SB3's 256 (each gradient step runs the CNN of the actor, the critic and the target critic). The entropy
# coefficient is SB3's `auto` (learned, towards the target entropy -dim(actions)).
#
# The actor and each of the two critics have their own copy of the paper's CNN (SB3's share_features_extractor
# false for SAC) and rl-zoo's "small" heads, two hidden layers of 64 on the CNN's 64 features: a critic reads the
# features and the action together, and with ind_sb3's linear heads (net_arch []) its Q-value would be linear in the
# action, whose best value always lies at a bound.
default:
  learning_rate: 0.0003
  buffer_size: 15000
  learning_starts: 200
  batch_size: 64
  gamma: 0.8
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [64, 64]
