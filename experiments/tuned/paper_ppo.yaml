# Tuned ippo hyperparameters for experiment 'paper', written by python -m ind_sb3.tune.
# Study 'paper-ppo' (tuning/results/paper-ppo/study.log): best of 8 finished trials is trial 3, joint score 14.2477
# (last of 5 evaluations on 20 held-out episodes, evaluation seed 999, after 1000 training episodes per trial with seed 0).
# Command: python -m ind_sb3.tune --algo ppo --config experiments/paper.yaml --study paper-ppo --episodes 1000 --evals 5 --eval-episodes 20 --storage tuning/results/paper-ppo/study.log --report --out /tmp/pp
# Everything but algo, hyperparams, extractor and tag is experiments/paper.yaml's content.
# Benchmark: python -m ind_sb3.benchmark --config experiments/tuned/paper_ppo.yaml --algos ippo (leaderboard name ippo-tuned).
# ind_sb3 export origin: {"study": "paper-ppo", "storage": "tuning/results/paper-ppo/study.log", "trial": 3, "value": 14.247691946872042, "started": "2026-12-20T22:50:03.398740"}
name: paper
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 5
  observation:
    type: Kinematics
    features:
    - presence
    - x
    - y
    - vx
    - vy
    - cos_h
  action:
    type: DiscreteMetaAction
algo: ppo
episodes: 1000
seed: 0
hyperparams:
  ppo:
    learning_rate: 0.0008730897388239681
    n_steps: 512
    batch_size: 256
    n_epochs: 1
    gamma: 0.987329
    gae_lambda: 0.998155
    clip_range: 0.2907490101355187
    ent_coef: 4.0392156546586365e-05
extractor:
  n_filters: 32
  kernel_size: 2
  features_dim: 32
  negative_slope: 0.01
tag: tuned
