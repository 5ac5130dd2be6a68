# Tuned ippo hyperparameters for experiment 'light_traffic', written by python -m ind_sb3.tune.
# Study 'light_traffic-ppo' (postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning): best of 14 finished trials is trial 0, joint score 30.5269
# (last of 5 evaluations on 20 held-out episodes, evaluation seed 999, after 1000 training episodes per trial with seed 0).
# Command: python -m ind_sb3.tune --algo ppo --config experiments/light_traffic_ttc.yaml --study light_traffic-ppo --episodes 1000 --evals 5 --eval-episodes 20 --storage postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning --report --out tuning/results/light_traffic-ppo --copy-to tuning/results/light_traffic-ppo/study.log --export experiments/tuned/light_traffic_ppo.yaml
# Everything but algo, hyperparams, extractor and tag is experiments/light_traffic_ttc.yaml's content.
# Benchmark: python -m ind_sb3.benchmark --config experiments/tuned/light_traffic_ppo.yaml --algos ippo (leaderboard name ippo-tuned).
# ind_sb3 export origin: {"study": "light_traffic-ppo", "storage": "postgresql://postgres@127.0.0.1:5432/ind_sb3_tuning", "trial": 0, "value": 30.526899270386004, "started": "2026-12-20T19:27:47.391793"}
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
    features_range:
      x:
      - -100
      - 100
      y:
      - -16
      - 16
      vx:
      - -40
      - 40
      vy:
      - -40
      - 40
algo: ppo
episodes: 1000
seed: 0
hyperparams:
  ppo:
    learning_rate: 0.0005
    n_steps: 512
    batch_size: 64
    n_epochs: 10
    gamma: 0.8
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 1.0e-08
extractor:
  n_filters: 64
  kernel_size: 2
  features_dim: 64
  negative_slope: 0.01
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned
