# Light traffic, idqn with the tuned hyperparameters and the finer observation of
# experiments/light_traffic_fine_obs.yaml, and a training-only close-call penalty: on every step an agent ends with
# its time to collision (with what is ahead of or behind it in its lane) below 4 s, the reward its model learns
# from loses 1.0 * (1 - ttc / 4) (README: Semantics, Training reward); scores and boards keep the env's reward.
# Chosen over ttc_penalty 0.5 with ttc_threshold 3 on one training run each (seed 100, not a board seed),
# evaluated on the tuning scenes (evaluation seed 999, 100 episodes): 1.0 / 4 s gave 35.93 with a crash rate of
# 0.117, 0.5 / 3 s 33.46 and 0.183 (the finer observation alone: 33.2 and 0.207; IDM/MOBIL on the same scenes:
# 34.27, no crash).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_ttc.yaml --algos idqn
# (leaderboard name idqn-tuned-fine-obs-ttc, on the light_traffic board).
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
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-fine-obs-ttc
