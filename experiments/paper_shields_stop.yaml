# Paper setup, experiments/paper_shields_anticipate.yaml with env.headway_shield_stop: a SLOWER that leaves
# the car ahead too near brakes to that car's speed, below SLOWER's lowest target (a braking ability no
# action has; docs: Semantics). Designed on one training run (seed 100) and the tuning scenes (evaluation
# seed 999), not on a board's scenes.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_shields_stop.yaml --algos idqn
# (board name idqn-tuned-ttc-shields-stop on leaderboards/paper.csv; results: docs/boards/paper.md).
base: paper_shields_anticipate.yaml
env:
  headway_shield_stop: true
tag: tuned-ttc-shields-stop
