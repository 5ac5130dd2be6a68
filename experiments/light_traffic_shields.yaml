# Light traffic, experiments/light_traffic_shield.yaml (the tuned idqn set, the finer observation, the training-only
# close-call penalty, the lane-change shield) with a second shield on the speed: env.headway_shield: 3 drives an
# action as SLOWER when the car ahead, in the agent's lane or in the lane it changes to, is within 5 m (bumper to
# bumper) or closing in to meet it within 3 s (ind_sb3.envs.multi_agent.headway_is_safe), in training and in
# evaluation. The policy is learned; the shields are rules it did not learn, so its board rows carry their own name.
# Why: with the lane-change shield alone the crashes left are rear-ends after driving up to the car ahead (33 of
# 39 "too close", every one less than 1 s from it). The two shields on baselines that learn nothing (evaluation
# seed 999, 30 episodes): always IDLE crashes in 3% of the agent-episodes instead of 66% (score 30.5 against 20.1),
# random actions in 8% instead of 81% (30.3 against 13.2).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shields.yaml --algos idqn
# (leaderboard name idqn-tuned-fine-obs-ttc-shields, on the light_traffic board).
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  lane_change_shield: true
  headway_shield: 3.0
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
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-fine-obs-ttc-shields
