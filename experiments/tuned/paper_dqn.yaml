# Tuned idqn hyperparameters for experiment 'paper', written by python -m ind_sb3.tune.
# Study 'paper-dqn-ep1000' (postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning): best of 13 finished trials is trial 11, joint score 17.5428
# (last of 5 evaluations on 20 held-out episodes, evaluation seed 999, after 1000 training episodes per trial with seed 0).
# Command: python -m ind_sb3.tune --algo dqn --config experiments/paper.yaml --study paper-dqn-ep1000 --trials 40 --episodes 1000 --evals 5 --eval-episodes 20 --pruner hyperband --workers 2 --sampler-seed 0 --timeout 3000 --storage postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning
# (then the same with --report --copy-to tuning/results/paper-dqn-ep1000/study.log --out tuning/results/paper-dqn-ep1000 --export experiments/tuned/paper_dqn.yaml; a clone reads the copy with --storage tuning/results/paper-dqn-ep1000/study.log --report).
# Everything but algo, hyperparams, extractor and tag is experiments/paper.yaml's content.
# Benchmark: python -m ind_sb3.benchmark --config experiments/tuned/paper_dqn.yaml --algos idqn (leaderboard name idqn-tuned).
# ind_sb3 export origin: {"study": "paper-dqn-ep1000", "storage": "postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning", "trial": 11, "value": 17.542844598655194, "started": "2026-12-17T21:42:09.903206"}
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
    learning_rate: 0.0006062979199196592
    buffer_size: 50000
    learning_starts: 200
    batch_size: 32
    gamma: 0.733105
    train_freq: 4
    gradient_steps: 4
    target_update_interval: 50
    exploration_fraction: 0.4664983712634485
    exploration_final_eps: 0.04190564815973599
extractor:
  n_filters: 32
  kernel_size: 2
  features_dim: 128
  negative_slope: 0.01
tag: tuned
