name: merge
env_id: merge-v0
env:
  observation:
    type: Kinematics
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
  collision_reward: -1
  right_lane_reward: 0.1
  high_speed_reward: 0.2
  reward_speed_range:
  - 20
  - 30
  merging_speed_reward: -0.5
  lane_change_reward: -0.05
  controlled_vehicles: 3
  duration: 25
algo:
- qrdqn
- qrdqn
- qrdqn
episodes: 300
timesteps: null
seed: 0
hyperparams:
  qrdqn:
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
      n_quantiles: 25
extractor: {}
tag: ''
crash_penalty: 0.0
ttc_penalty: 0.0
ttc_threshold: 2.0
agents:
- agent: agent_0
  algo: qrdqn
  seed: 0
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
      n_quantiles: 25
- agent: agent_1
  algo: qrdqn
  seed: 1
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
      n_quantiles: 25
- agent: agent_2
  algo: qrdqn
  seed: 2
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
      n_quantiles: 25
