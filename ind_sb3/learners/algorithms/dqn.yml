# ind_sb3's DQN defaults, as data (rl-baselines3-zoo's hyperparams/<algo>.yml): `default` applies everywhere; a
# section named after a scenario (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids.
# An experiment's `hyperparams.dqn` is merged over both, and a run folder records the result.
#
# The defaults follow highway-env's own Stable-Baselines3 examples for highway-v0 (short horizon gamma 0.8, a
# small replay buffer, frequent target updates), which learn within a few thousand steps; SB3's generic defaults
# (1M buffer, target update every 10k steps) are made for Atari-length runs. DQN explores over 30% of the budget
# rather than SB3's 10%: with several agents, each one's early experience is noisier.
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
