# Light traffic, idqn with the tuned hyperparameters of experiments/tuned/light_traffic_dqn.yaml (study
# 'light_traffic-dqn', trial 13) and a training-only crash penalty of 20: each model learns from its agent's env
# reward minus 20 on the step it crashes; scores and boards keep the env's reward (README: Semantics, Training
# reward). The penalty was chosen between 5 and 20 on one training run each (seed 100, not a board seed),
# evaluated on the tuning scenes (evaluation seed 999, 100 episodes), not on the board's: 20 gave 35.07 with a
# crash rate of 0.153, 5 gave 33.70 and 0.187 (IDM/MOBIL on the same scenes: 34.27, no crash).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_crash_penalty.yaml --algos idqn
# (leaderboard name idqn-tuned-cp20, on the light_traffic board).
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
crash_penalty: 20
tag: tuned-cp20
