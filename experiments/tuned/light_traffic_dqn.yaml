# Tuned idqn hyperparameters for experiment 'light_traffic', written by python -m ind_sb3.tune.
# Study 'light_traffic-dqn' (postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning): best of 17 finished trials is trial 13, joint score 35.0890
# (last of 5 evaluations on 20 held-out episodes, evaluation seed 999, after 1000 training episodes per trial with seed 0).
# Command: python -m ind_sb3.tune --algo dqn --config experiments/light_traffic.yaml --trials 40 --episodes 1000 --evals 5 --eval-episodes 20 --pruner hyperband --workers 2 --sampler-seed 0 --timeout 3600 --storage postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning
# Everything but algo, hyperparams, extractor and tag is experiments/light_traffic.yaml's content.
# Benchmark: python -m ind_sb3.benchmark --config experiments/tuned/light_traffic_dqn.yaml --algos idqn (leaderboard name idqn-tuned).
# ind_sb3 export origin: {"study": "light_traffic-dqn", "storage": "postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning", "trial": 13, "value": 35.088990871189594, "started": "2026-12-15T22:35:36.357154"}
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  observation:
    type: Kinematics
    features:
    - presence
    - x
    - y
    - vx
    - vy
    - cos_h
algo: dqn
episodes: 1000
seed: 0
hyperparams:
  dqn:
    learning_rate: 0.0006759587871691443
    buffer_size: 15000
    learning_starts: 200
    batch_size: 64
    gamma: 0.969167
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 1000
    exploration_fraction: 0.1932604009701222
    exploration_final_eps: 0.03310718276222811
extractor:
  n_filters: 128
  kernel_size: 2
  features_dim: 64
  negative_slope: 0.01
tag: tuned
