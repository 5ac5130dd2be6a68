# Paper setup, idqn-tuned-ttc (experiments/paper_ttc.yaml) with a curriculum over traffic density: the first 300
# of the 1000 training episodes drive in light traffic (vehicles_density 1, light_traffic.yaml's), the other 700
# at the paper's density 5, which every evaluation uses (docs: Training, Curriculum).
# Trial (one seed no board uses, evaluated on tuning's scenes):
#   python -m ind_sb3.run --config experiments/paper_ttc_curriculum.yaml --seed 1000 --out runs/trials
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ttc_curriculum.yaml --algos idqn
# (board name idqn-tuned-ttc-curriculum on leaderboards/paper.csv).
base: paper_ttc.yaml
tag: tuned-ttc-curriculum
curriculum:
  - episodes: 300
    env: {vehicles_density: 1}
