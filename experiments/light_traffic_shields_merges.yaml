# Light traffic, experiments/light_traffic_shields_anticipate.yaml with env.lane_change_shield_merges: true: the
# lane-change rule also reads the lane beyond the new one, whose cars may merge into it in the same step (README:
# Semantics). Why: of the 9 crashes after spawn of the anticipating board's seeds 0 and 1 (100 evaluation episodes
# each, python -m ind_sb3.replay RUN_DIR --seed S --all), 5 were lane changes into a lane that a car of the traffic
# entered from the other side at the same time. Those two runs' models evaluated behind this key (python -m
# ind_sb3.evaluate RUN_DIR --seed S --set env.lane_change_shield_merges=true; the rule at test time only): 38.66
# with no crash (seed 0) and 38.81 with a crash rate of 0.003 (seed 1), against 38.46 / 0.010 and 38.55 / 0.020
# without it.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields_merges.yaml --algos idqn
# --seeds 0 1 2 3 4 (leaderboard name idqn-tuned-fine-obs-ttc-shields-merges, on the light_traffic board): IQM
# 38.3 [38.1, 38.7] with a crash rate of 0.000 [0.000, 0.002] on five seeds (one crash in 1500 agent-episodes),
# against IDM/MOBIL's 34.2 with none.
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  lane_change_shield: true
  lane_change_shield_merges: true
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
tag: tuned-fine-obs-ttc-shields-merges
