# Light traffic, idqn-tuned-fine-obs-ttc (experiments/light_traffic_ttc.yaml, the board's best learner without
# rules) with 3-step returns: SB3's DQN(n_steps=3), so the cost of a crash or a close call reaches the decisions
# three steps before it without waiting for the bootstrap to carry it back (docs: Adding an algorithm).
# Trial (one seed no board uses, evaluated on tuning's scenes):
#   python -m ind_sb3.run --config experiments/light_traffic_ttc_nstep.yaml --seed 1000 --out runs/trials
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_ttc_nstep.yaml --algos idqn
# (board name idqn-tuned-fine-obs-ttc-nstep3 on leaderboards/light_traffic.csv).
base: light_traffic_ttc.yaml
tag: tuned-fine-obs-ttc-nstep3
hyperparams:
  dqn:
    n_steps: 3
