# Paper setup, experiments/paper_shields.yaml with env.headway_shield_anticipate: true: the headway rule reads the
# closing speed at the speed the action heads for (FASTER's next target speed; README: Semantics), as
# experiments/light_traffic_shields_anticipate.yaml does on light traffic. On one training run (seed 100, not a
# board seed), evaluated on the tuning scenes (evaluation seed 999, 100 episodes): 23.47 with a crash rate of 0.387
# (0.303 at spawn), against paper_shields.yaml's 22.68 and 0.407 (0.297) and IDM/MOBIL's 23.53 and 0.320 (0.317) on
# the same scenes.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_shields_anticipate.yaml --algos idqn
# (leaderboard name idqn-tuned-ttc-shields-anticipate, on the paper board).
name: paper
env_id: highway-v0
env:
  lane_change_shield: true
  headway_shield: 3.0
  headway_shield_anticipate: true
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
tag: tuned-ttc-shields-anticipate
