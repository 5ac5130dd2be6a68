# Light traffic, idqn with the tuned hyperparameters of experiments/tuned/light_traffic_dqn.yaml and a finer
# Kinematics normalisation: x over +-100 m, vx and vy over +-40 m/s instead of highway-env's +-200 m and
# +-80 m/s, so that a car near ahead and its closing speed are read at twice the resolution.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_fine_obs.yaml --algos idqn
# (board name idqn-tuned-fine-obs on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: tuned/light_traffic_dqn.yaml
env:
  observation:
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
tag: tuned-fine-obs
