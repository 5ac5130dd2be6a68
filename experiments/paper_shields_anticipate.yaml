# Paper setup, experiments/paper_shields.yaml with env.headway_shield_anticipate, as
# experiments/light_traffic_shields_anticipate.yaml on light traffic.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_shields_anticipate.yaml --algos idqn
# (board name idqn-tuned-ttc-shields-anticipate on leaderboards/paper.csv; results: docs/boards/paper.md).
base: paper_shields.yaml
env:
  headway_shield_anticipate: true
tag: tuned-ttc-shields-anticipate
