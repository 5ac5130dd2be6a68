# Paper setup, IPPO behind the two rules of experiments/paper_shields.yaml, with the close-call penalty,
# ind_sb3's PPO defaults (ind_sb3/learners/algorithms/ppo.yml) and the tuned idqn set's features extractor.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ppo_shields.yaml --algos ippo
# (board name ippo-ttc-shields on leaderboards/paper.csv; results: docs/boards/paper.md).
base: paper.yaml
env:
  lane_change_shield: true
  headway_shield: 3.0
algo: ppo
extractor:
  n_filters: 32
  kernel_size: 2
  features_dim: 128
  negative_slope: 0.01
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: ttc-shields
