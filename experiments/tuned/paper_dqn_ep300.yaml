# Tuned idqn hyperparameters for experiment 'paper', written by python -m ind_sb3.tune.
# Study 'paper-dqn' (tuning/studies/paper-dqn.log, committed as tuning/results/paper-dqn/study.log): best of 28 finished trials is trial 12, joint score 14.3562
# (last of 4 evaluations on 25 held-out episodes, evaluation seed 999, after 300 training episodes per trial with seed 0).
# Command: python -m ind_sb3.tune --algo dqn --config experiments/paper.yaml --trials 40 --episodes 300 --eval-episodes 25 --evals 4 --workers 2 --sampler-seed 0 --timeout 3000
# Everything but algo, hyperparams, extractor and tag is experiments/paper.yaml's content.
# Benchmark: python -m ind_sb3.benchmark --config experiments/tuned/paper_dqn_ep300.yaml --algos idqn (leaderboard name idqn-tuned).
# Tuned at 300 episodes per trial; superseded by experiments/tuned/paper_dqn.yaml (tuned at the full 1000). Kept, unchanged
# but for these comments, because the paper board's first idqn-tuned rows were trained with it (their config hash).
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
algo: dqn
episodes: 1000
seed: 0
hyperparams:
  dqn:
    learning_rate: 0.0010584342718211442
    buffer_size: 100000
    learning_starts: 500
    batch_size: 32
    gamma: 0.746444
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_fraction: 0.12077211520936387
    exploration_final_eps: 0.06326869365974039
extractor:
  n_filters: 64
  kernel_size: 2
  features_dim: 32
  negative_slope: 0.01
tag: tuned
