# Light traffic, experiments/light_traffic_ttc.yaml behind the lane-change rule (env.lane_change_shield: a
# lane change into an unsafe gap is driven as IDLE; docs: Rules behind a row), in training and evaluation.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shield.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc-shield on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic_ttc.yaml
env:
  lane_change_shield: true
tag: tuned-fine-obs-ttc-shield
