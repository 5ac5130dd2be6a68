name: racetrack
env_id: racetrack-v0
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
    - sin_h
    - lat_off
    - ang_off
  action:
    type: DiscreteAction
    longitudinal: false
    lateral: true
    actions_per_axis: 5
  simulation_frequency: 15
  policy_frequency: 5
  other_vehicles_type: highway_env.vehicle.behavior.IDMVehicle
  screen_width: 600
  screen_height: 600
  centering_position:
  - 0.5
  - 0.5
  scaling: 5.5
  show_trajectories: false
  render_agent: true
  offscreen_rendering: null
  manual_control: false
  real_time_rendering: false
  neighbour_vehicles_connected_lanes: false
  duration: 40
  collision_reward: -1
  lane_centering_cost: 4
  lane_centering_reward: 1
  action_reward: -0.3
  controlled_vehicles: 3
  other_vehicles: 1
  speed_limit: 10.0
  terminate_off_road: true
algo:
- dqn
- dqn
- dqn
episodes: 60
timesteps: null
seed: 5
hyperparams:
  dqn:
    learning_rate: 0.0005
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.8
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_fraction: 0.3
    exploration_final_eps: 0.05
extractor: {}
tag: ''
crash_penalty: 0.0
ttc_penalty: 0.0
ttc_threshold: 2.0
agents:
- agent: agent_0
  algo: dqn
  seed: 5
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.8
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_fraction: 0.3
    exploration_final_eps: 0.05
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_1
  algo: dqn
  seed: 6
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.8
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_fraction: 0.3
    exploration_final_eps: 0.05
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_2
  algo: dqn
  seed: 7
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.8
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_fraction: 0.3
    exploration_final_eps: 0.05
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
