# Light traffic, idqn with the tuned hyperparameters of experiments/tuned/light_traffic_dqn.yaml and a
# training-only crash penalty of 20 (docs: Semantics, Training reward; scores and boards keep the env's reward).
# The penalty was chosen between 5 and 20 on one training run each (seed 100, evaluation seed 999: the tuning
# scenes, not a board's).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_crash_penalty.yaml --algos idqn
# (board name idqn-tuned-cp20 on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: tuned/light_traffic_dqn.yaml
crash_penalty: 20
tag: tuned-cp20
