# ind_sb3's PPO defaults, as data (rl-baselines3-zoo's hyperparams/<algo>.yml): `default` applies everywhere; a
# section named after a scenario (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids.
# An experiment's `hyperparams.ppo` is merged over both, and a run folder records the result.
#
# highway-env's short horizon (gamma 0.8) as for DQN; rollouts of 512 steps per model and minibatches of 64.
default:
  learning_rate: 0.0005
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.8
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
