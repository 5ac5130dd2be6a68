# Light traffic, experiments/light_traffic_shields_anticipate.yaml with env.lane_change_shield_merges: the
# lane-change rule also reads the lane beyond the new one. Designed on the crashes of the anticipating row's
# board seeds 0 and 1 (its own evaluation scenes): its board rows of those seeds are not a fair test of it;
# fresh seeds (5-9) are.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields_merges.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc-shields-merges on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic_shields_anticipate.yaml
env:
  lane_change_shield_merges: true
tag: tuned-fine-obs-ttc-shields-merges
