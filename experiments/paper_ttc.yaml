# Paper setup, idqn with the tuned hyperparameters of experiments/tuned/paper_dqn.yaml and the training-only
# close-call penalty of experiments/light_traffic_ttc.yaml (below 4 s of time to collision, 1.0 * (1 - ttc /
# 4); docs: Semantics, Training reward).
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ttc.yaml --algos idqn
# (board name idqn-tuned-ttc on leaderboards/paper.csv; results: docs/boards/paper.md).
base: tuned/paper_dqn.yaml
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-ttc
