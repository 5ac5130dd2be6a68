# Paper setup, experiments/paper_ttc.yaml behind the lane-change and headway rules of
# experiments/light_traffic_shields.yaml (docs: Rules behind a row), in training and evaluation.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_shields.yaml --algos idqn
# (board name idqn-tuned-ttc-shields on leaderboards/paper.csv; results: docs/boards/paper.md).
base: paper_ttc.yaml
env:
  lane_change_shield: true
  headway_shield: 3.0
tag: tuned-ttc-shields
