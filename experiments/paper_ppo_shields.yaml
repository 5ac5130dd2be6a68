# Paper setup, IPPO behind the two shields: experiments/paper_shields.yaml (the paper's env, the close-call penalty,
# env.lane_change_shield and env.headway_shield: 3; Semantics) with algo ppo and ind_sb3's PPO defaults
# (ind_sb3/learners/algorithms/ppo.yml), the tuned idqn set's features extractor kept. Why: tuned without shields,
# PPO's best finding on this setup is to brake all the time (experiments/tuned/paper_ppo.yaml, 14.25 on its study's
# scenes, the slower baseline's score); behind the shields braking is no longer the only safe choice. On one training
# run (seed 100, not a board seed), evaluated on the tuning scenes (evaluation seed 999, 100 episodes): 20.44 with a
# crash rate of 0.467 (0.303 at spawn), against the shielded idqn's 22.68 / 0.407 and IDM/MOBIL's 23.53 / 0.320.
# Benchmark: python -m ind_sb3.benchmark --config experiments/paper_ppo_shields.yaml --algos ippo
# (leaderboard name ippo-ttc-shields, on the paper board).
name: paper
env_id: highway-v0
env:
  lane_change_shield: true
  headway_shield: 3.0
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
extractor:
  n_filters: 32
  kernel_size: 2
  features_dim: 128
  negative_slope: 0.01
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: ttc-shields
