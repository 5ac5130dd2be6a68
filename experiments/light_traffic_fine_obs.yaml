# Light traffic, idqn with the tuned hyperparameters of experiments/tuned/light_traffic_dqn.yaml (study
# 'light_traffic-dqn', trial 13) and a finer Kinematics normalisation: x over +-100 m, vx and vy over +-40 m/s
# instead of highway-env's default +-200 m and +-80 m/s (y as the default's on 4 lanes; the agent's own speed, in
# its first row, is still below the clip). A car 10 m ahead closing at 8 m/s is 0.1 and -0.2 instead of 0.05 and
# -0.1. On one training run (seed 100, not a board seed) evaluated on the tuning scenes (evaluation seed 999, 100
# episodes) it gave 33.2 with a crash rate of 0.207, the tuned set alone 32.1 and 0.263 (README: Light traffic,
# Where the learners crash).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_fine_obs.yaml --algos idqn
# (leaderboard name idqn-tuned-fine-obs, on the light_traffic board).
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  observation:
    type: Kinematics
    features:
    - presence
    - x
    - y
    - vx
    - vy
    - cos_h
    features_range:
      x:
      - -100
      - 100
      y:
      - -16
      - 16
      vx:
      - -40
      - 40
      vy:
      - -40
      - 40
algo: dqn
episodes: 1000
seed: 0
hyperparams:
  dqn:
    learning_rate: 0.0006759587871691443
    buffer_size: 15000
    learning_starts: 200
    batch_size: 64
    gamma: 0.969167
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 1000
    exploration_fraction: 0.1932604009701222
    exploration_final_eps: 0.03310718276222811
extractor:
  n_filters: 128
  kernel_size: 2
  features_dim: 64
  negative_slope: 0.01
tag: tuned-fine-obs
