# Light traffic, experiments/light_traffic_shields.yaml with env.headway_shield_anticipate: true: the headway rule
# reads the closing speed at the speed the action heads for (FASTER's next target speed; Semantics), so a FASTER
# towards the car ahead is braked before it is made. Why: 4 of the 8 crashes left behind the two shields (one
# training run, seed 100, evaluation seed 999) came after a FASTER the rule let through with 3 s or more to the car
# ahead at the speed before it. Same run and scenes with this key: 38.90 with a crash rate of 0.003 (1 crash in 300
# agent-episodes, a lane change), against 38.44 and 0.027 without it and IDM/MOBIL's 34.27 and 0.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields_anticipate.yaml --algos idqn
# (leaderboard name idqn-tuned-fine-obs-ttc-shields-anticipate, on the light_traffic board).
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  lane_change_shield: true
  headway_shield: 3.0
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
  headway_shield_anticipate: true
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
tag: tuned-fine-obs-ttc-shields-anticipate
