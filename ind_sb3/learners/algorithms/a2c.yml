# ind_sb3's A2C defaults (Stable-Baselines3's A2C), as data (rl-baselines3-zoo's hyperparams/<algo>.yml): `default`
# applies everywhere; a section named after a scenario (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that
# scenario's env ids. An experiment's `hyperparams.a2c` is merged over both, and a run folder records the result.
#
# highway-env's short horizon (gamma 0.8) and GAE 0.95, as ppo.yml. SB3's n_steps 5 is meant for 8 to 16 parallel
# envs (rl-zoo3's A2C settings: 40 to 80 transitions per update); each model here steps one env, so a rollout of
# 64 steps gives one update a comparable batch (one to two highway episodes). Learning rate, gradient-norm clipping,
# RMSprop and the value coefficient are SB3's (its RMSprop settings are the A2C paper's); no entropy bonus, as
# ppo.yml.
default:
  learning_rate: 0.0007
  n_steps: 64
  gamma: 0.8
  gae_lambda: 0.95
  ent_coef: 0.0
  max_grad_norm: 0.5
