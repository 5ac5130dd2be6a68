# ind_sb3's RecurrentPPO defaults (sb3-contrib's RecurrentPPO, an LSTM policy), as data (rl-baselines3-zoo's
# hyperparams/<algo>.yml): `default` applies everywhere; a section named after a scenario
# (ind_sb3.envs.scenarios.SCENARIOS) is merged over it for that scenario's env ids. An experiment's
# `hyperparams.recurrentppo` is merged over both (`policy_kwargs` key by key), and a run folder records the result.
#
# PPO's settings (ppo.yml: rollouts of 512 steps, gamma 0.8, GAE 0.95, clipping 0.2, 10 epochs) with an LSTM
# between the paper's CNN and the linear heads: the CNN reads each observation (5 observed vehicles), the LSTM
# carries what earlier steps showed. batch_size counts steps, split into sequences at episode starts; 128 is
# sb3-contrib's default (a rollout of 512 steps holds a dozen highway episodes, so a minibatch holds two or three
# whole sequences). lstm_hidden_size 64, the width of the CNN's features it reads (rl-zoo3's ppo_lstm.yml uses 128
# on its PyBullet tasks, sb3-contrib's default is 256); the critic has its own LSTM (enable_critic_lstm,
# sb3-contrib's default).
default:
  learning_rate: 0.0005
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.8
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    lstm_hidden_size: 64
