# ind_sb3's QR-DQN defaults (sb3-contrib's QRDQN), as data (rl-baselines3-zoo's hyperparams/<algo>.yml): `default`
# applies everywhere; a section named after a scenario (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that
# scenario's env ids. An experiment's `hyperparams.qrdqn` is merged over both (`policy_kwargs` key by key), and a run
# folder records the result.
#
# QR-DQN is DQN with a distribution of returns (n_quantiles quantiles per action) in place of one Q-value, so it
# starts from ind_sb3's DQN defaults (dqn.yml: highway-env's short horizon, small replay buffer, frequent target
# updates, exploration over 30% of the budget), which makes IQR-DQN and IDQN differ only in the value head.
# sb3-contrib's own defaults (1M buffer, target update every 10k steps, 0.5% exploration) are the QR-DQN paper's
# Atari settings.
#
# n_quantiles is a policy keyword: 25, rl-zoo3's tuned value for Acrobot and MountainCar (its CartPole uses 10,
# Atari the library's 200). The return of a highway episode of a few dozen decisions needs no finer distribution,
# and the quantile Huber loss costs n_quantiles^2 per sample (200 quantiles would make each gradient step ~64 times
# the loss work of 25). Adam's eps stays sb3-contrib's 0.01 / batch_size (the paper's, for batches of 32).
default:
  learning_rate: 0.0005
  buffer_size: 15000
  learning_starts: 200
  batch_size: 32
  gamma: 0.8
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 50
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
  policy_kwargs:
    n_quantiles: 25
