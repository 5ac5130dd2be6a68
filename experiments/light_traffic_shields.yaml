# Light traffic, experiments/light_traffic_shield.yaml with the headway rule too (env.headway_shield: 3, an
# action that leaves less than 3 s to meet the car ahead is driven as SLOWER; docs: Rules behind a row).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc-shields on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic_shield.yaml
env:
  headway_shield: 3.0
tag: tuned-fine-obs-ttc-shields
