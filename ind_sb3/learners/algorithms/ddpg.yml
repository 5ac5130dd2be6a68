# ind_sb3's DDPG defaults (Stable-Baselines3's DDPG, continuous actions), as data (rl-baselines3-zoo's
# hyperparams/<algo>.yml): `default` applies everywhere; a section named after a scenario
# (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids. An experiment's `hyperparams.ddpg`
# is merged over both (`policy_kwargs` key by key), and a run folder records the result.
#
# td3.yml's settings (SB3's DDPG is its TD3 with one critic, no target policy smoothing and no policy delay), so
# IDDPG and ITD3 differ in those three only: gamma 0.8, a 15,000-transition buffer, 200 warm-up steps, one gradient
# step per env step, minibatches of 64, SB3's learning rate 1e-3 and Polyak coefficient 0.005, rl-zoo's
# noise_type normal with noise_std 0.1, and rl-zoo's "small" heads on the paper's CNN.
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
