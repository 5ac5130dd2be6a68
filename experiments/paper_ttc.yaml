# Paper setup, idqn with the tuned hyperparameters of experiments/tuned/paper_dqn.yaml (study 'paper-dqn-ep1000',
# trial 11) and the training-only close-call penalty of experiments/light_traffic_ttc.yaml: on every step an agent
# ends with its time to collision (with what is ahead of or behind it in its lane) below 4 s, the reward its model
# learns from loses 1.0 * (1 - ttc / 4) (README: Semantics, Training reward); scores and boards keep the env's
# reward. On one training run each (seed 100, not a board seed), evaluated on the tuning scenes (evaluation seed
# 999, 100 episodes): 19.03 with a crash rate of 0.510 (0.303 at spawn), against paper_dqn.yaml's 16.16 and 0.607
# (0.310 at spawn) on the same seed and scenes.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ttc.yaml --algos idqn
# (leaderboard name idqn-tuned-ttc, on the paper board).
name: paper
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 5
  observation:
    type: Kinematics
    features:
    - presence
    - x
    - y
    - vx
    - vy
    - cos_h
  action:
    type: DiscreteMetaAction
algo: dqn
episodes: 1000
seed: 0
hyperparams:
  dqn:
    learning_rate: 0.0006062979199196592
    buffer_size: 50000
    learning_starts: 200
    batch_size: 32
    gamma: 0.733105
    train_freq: 4
    gradient_steps: 4
    target_update_interval: 50
    exploration_fraction: 0.4664983712634485
    exploration_final_eps: 0.04190564815973599
extractor:
  n_filters: 32
  kernel_size: 2
  features_dim: 128
  negative_slope: 0.01
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-ttc
