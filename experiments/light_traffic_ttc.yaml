# Light traffic, experiments/light_traffic_fine_obs.yaml with a training-only close-call penalty: on every
# step an agent ends with its time to collision below 4 s, the reward its model learns from loses
# 1.0 * (1 - ttc / 4) (docs: Semantics, Training reward); scores and boards keep the env's reward.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_ttc.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic_fine_obs.yaml
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-fine-obs-ttc
