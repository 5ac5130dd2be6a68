# Light traffic, experiments/light_traffic_shields.yaml with env.headway_shield_anticipate: the headway rule
# reads the closing speed at the speed the action heads for. Designed on one training run (seed 100) and the
# tuning scenes (evaluation seed 999), not on a board's scenes.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields_anticipate.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc-shields-anticipate on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic_shields.yaml
env:
  headway_shield_anticipate: true
tag: tuned-fine-obs-ttc-shields-anticipate
