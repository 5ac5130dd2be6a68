name: roundabout
env_id: roundabout-v0
env:
  observation:
    type: Kinematics
    absolute: true
    features_range:
      x:
      - -100
      - 100
      y:
      - -100
      - 100
      vx:
      - -15
      - 15
      vy:
      - -15
      - 15
  action:
    type: DiscreteMetaAction
    target_speeds:
    - 0
    - 8
    - 16
  simulation_frequency: 15
  policy_frequency: 1
  other_vehicles_type: highway_env.vehicle.behavior.IDMVehicle
  screen_width: 600
  screen_height: 600
  centering_position:
  - 0.5
  - 0.6
  scaling: 5.5
  show_trajectories: false
  render_agent: true
  offscreen_rendering: null
  manual_control: false
  real_time_rendering: false
  neighbour_vehicles_connected_lanes: false
  incoming_vehicle_destination: null
  collision_reward: -1
  high_speed_reward: 0.2
  right_lane_reward: 0
  lane_change_reward: -0.05
  duration: 11
  normalize_reward: true
  controlled_vehicles: 3
algo:
- ppo
- ppo
- ppo
episodes: 300
timesteps: null
seed: 6
hyperparams:
  ppo:
    learning_rate: 0.0005
    n_steps: 512
    batch_size: 64
    n_epochs: 10
    gamma: 0.8
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
extractor: {}
tag: ''
crash_penalty: 0.0
ttc_penalty: 0.0
ttc_threshold: 2.0
agents:
- agent: agent_0
  algo: ppo
  seed: 6
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    n_steps: 512
    batch_size: 64
    n_epochs: 10
    gamma: 0.8
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_1
  algo: ppo
  seed: 7
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    n_steps: 512
    batch_size: 64
    n_epochs: 10
    gamma: 0.8
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_2
  algo: ppo
  seed: 8
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0005
    n_steps: 512
    batch_size: 64
    n_epochs: 10
    gamma: 0.8
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
