# Light traffic, experiments/light_traffic_ttc.yaml (the tuned idqn set, the finer observation, the training-only
# close-call penalty) with highway-env's lane changes behind a shield: env.lane_change_shield drives a lane change
# as IDLE when the new lane has a vehicle within 5 m ahead or behind (bumper to bumper), or one closing in to meet
# the agent within 2 s (ind_sb3.envs.multi_agent.lane_change_is_safe), in training and in evaluation. The policy is
# learned; the shield is a rule it did not learn, so its board rows carry their own name. Why: replaying the 100
# evaluation episodes of light_traffic_ttc.yaml's seed-100 run sorts its crashes by the decision they came on
# (python -m ind_sb3.replay RUN_DIR --seed 999 --all), and lane changes into such gaps are 16 of its 35. On one
# training run (seed 100, evaluated on evaluation seed 999, 100 episodes) it gave 35.52 with a crash rate of 0.130
# against 35.93 and 0.117 without the shield: the cut-ins are gone, the agents now hit the car ahead instead
# (README: Light traffic, The shield removes the cut-ins, not the crashes).
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_shield.yaml --algos idqn
# (leaderboard name idqn-tuned-fine-obs-ttc-shield, on the light_traffic board).
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  lane_change_shield: true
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
tag: tuned-fine-obs-ttc-shield
