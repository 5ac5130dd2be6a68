# Paper setup, idqn-tuned-ttc (experiments/paper_ttc.yaml) with 3-step returns: SB3's DQN(n_steps=3), whose
# replay buffer (NStepReplayBuffer) bootstraps from the state three decisions later, so a crash's cost reaches
# the decisions that led to it sooner (docs: Training).
# Trial (one seed no board uses, evaluated on tuning's scenes):
#   python -m ind_sb3.run --config experiments/paper_ttc_nstep.yaml --seed 1000 --out runs/trials
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ttc_nstep.yaml --algos idqn
# (board name idqn-tuned-ttc-nstep3 on leaderboards/paper.csv).
base: paper_ttc.yaml
tag: tuned-ttc-nstep3
hyperparams:
  dqn:
    n_steps: 3
