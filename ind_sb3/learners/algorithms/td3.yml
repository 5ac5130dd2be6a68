# ind_sb3's TD3 defaults (Stable-Baselines3's TD3, continuous actions), as data (rl-baselines3-zoo's
# hyperparams/<algo>.yml): `default` applies everywhere; a section named after a scenario
# (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids. An experiment's `hyperparams.td3`
# is merged over both (`policy_kwargs` key by key), and a run folder records the result.
#
# sac.yml's replay settings (dqn.yml's: gamma 0.8, a 15,000-transition buffer, 200 warm-up steps, one gradient step
# per env step, minibatches of 64) and heads (rl-zoo's "small": two hidden layers of 64 on the paper's CNN, one CNN
# copy for the actor and one for the critics), with SB3's TD3 learning rate (1e-3) and Polyak coefficient (0.005),
# target policy smoothing (0.2, clipped at 0.5) and policy delay (2). The exploration noise is rl-zoo's way of
# writing it, as data: noise_type normal, noise_std 0.1 (rl-zoo's TD3 settings), which ind_sb3 builds into SB3's
# NormalActionNoise with one sigma per action dimension; noise_type null explores through the warm-up only.
default:
  learning_rate: 0.001
  buffer_size: 15000
  learning_starts: 200
  batch_size: 64
  gamma: 0.8
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch: [64, 64]
