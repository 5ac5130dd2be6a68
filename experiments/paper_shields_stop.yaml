# Paper setup, experiments/paper_shields_anticipate.yaml with env.headway_shield_stop: true: a SLOWER that leaves the
# car ahead too near brakes to that car's speed where it is below SLOWER's lowest target (20 m/s), down to a stop
# behind a wreck (README: Semantics). Why: of the 25 crashes after spawn left behind the three rules (one training
# run, seed 100, evaluation seed 999, 100 episodes), 23 were "too close" and 14 of them into a car standing or nearly
# standing ahead (closing at 17 m/s or more): wrecks and the traffic stopped behind them, which a meta-action vehicle at
# 20 m/s cannot stop for (python -m ind_sb3.replay RUN_DIR --seed 999 --all on that run).
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_shields_stop.yaml --algos idqn
# (leaderboard name idqn-tuned-ttc-shields-stop, on the paper board).
name: paper
env_id: highway-v0
env:
  lane_change_shield: true
  headway_shield: 3.0
  headway_shield_anticipate: true
  headway_shield_stop: true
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
tag: tuned-ttc-shields-stop
