# ind_sb3's TRPO defaults (sb3-contrib's TRPO), as data (rl-baselines3-zoo's hyperparams/<algo>.yml): `default`
# applies everywhere; a section named after a scenario (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that
# scenario's env ids. An experiment's `hyperparams.trpo` is merged over both, and a run folder records the result.
#
# The rollout of ppo.yml (512 steps per model, highway-env's gamma 0.8, GAE 0.95), so ITRPO and IPPO differ in the
# policy update only: TRPO takes one natural-gradient step per rollout under a KL bound (target_kl, sb3-contrib's
# 0.01, found by conjugate gradients and a line search) where PPO takes clipped epochs. learning_rate and
# batch_size are the critic's (n_critic_updates passes of minibatches of 64, as ppo.yml's); sb3-contrib's
# defaults for the rest.
default:
  learning_rate: 0.0005
  n_steps: 512
  batch_size: 64
  gamma: 0.8
  gae_lambda: 0.95
  target_kl: 0.01
  n_critic_updates: 10
  cg_max_steps: 15
