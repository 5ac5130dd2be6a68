name: paper
env_id: highway-v0
env:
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
  simulation_frequency: 15
  policy_frequency: 1
  other_vehicles_type: highway_env.vehicle.behavior.IDMVehicle
  screen_width: 600
  screen_height: 150
  centering_position:
  - 0.3
  - 0.5
  scaling: 5.5
  show_trajectories: false
  render_agent: true
  offscreen_rendering: null
  manual_control: false
  real_time_rendering: false
  neighbour_vehicles_connected_lanes: false
  lanes_count: 4
  vehicles_count: 10
  controlled_vehicles: 3
  initial_lane_id: null
  duration: 40
  ego_spacing: 2
  vehicles_density: 5
  collision_reward: -1
  right_lane_reward: 0.1
  high_speed_reward: 0.4
  lane_change_reward: 0
  reward_speed_range:
  - 20
  - 30
  normalize_reward: true
  offroad_terminal: false
  lane_change_shield: true
  headway_shield: 3.0
  headway_shield_anticipate: true
  headway_shield_stop: true
algo:
- dqn
- dqn
- dqn
episodes: 1000
timesteps: null
seed: 5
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
tag: tuned-ttc-shields-stop
crash_penalty: 0.0
ttc_penalty: 1.0
ttc_threshold: 4.0
agents:
- agent: agent_0
  algo: dqn
  seed: 5
  policy: MlpPolicy
  kwargs:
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
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 32
        kernel_size: 2
        features_dim: 128
        negative_slope: 0.01
      net_arch: []
- agent: agent_1
  algo: dqn
  seed: 6
  policy: MlpPolicy
  kwargs:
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
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 32
        kernel_size: 2
        features_dim: 128
        negative_slope: 0.01
      net_arch: []
- agent: agent_2
  algo: dqn
  seed: 7
  policy: MlpPolicy
  kwargs:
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
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 32
        kernel_size: 2
        features_dim: 128
        negative_slope: 0.01
      net_arch: []
