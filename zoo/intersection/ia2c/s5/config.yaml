name: intersection
env_id: intersection-v0
env:
  observation:
    type: Kinematics
    vehicles_count: 15
    features:
    - presence
    - x
    - y
    - vx
    - vy
    - cos_h
    - sin_h
    features_range:
      x:
      - -100
      - 100
      y:
      - -100
      - 100
      vx:
      - -20
      - 20
      vy:
      - -20
      - 20
    absolute: true
    observe_intentions: false
  action:
    type: DiscreteMetaAction
    longitudinal: true
    lateral: false
    target_speeds:
    - 0
    - 4.5
    - 9
  simulation_frequency: 15
  policy_frequency: 1
  other_vehicles_type: ind_sb3.envs.scenarios.intersection.IntersectionIDMVehicle
  screen_width: 600
  screen_height: 600
  centering_position:
  - 0.5
  - 0.6
  scaling: 7.15
  show_trajectories: false
  render_agent: true
  offscreen_rendering: null
  manual_control: false
  real_time_rendering: false
  neighbour_vehicles_connected_lanes: false
  duration: 13
  destination: null
  controlled_vehicles: 3
  initial_vehicle_count: 10
  spawn_probability: 0.6
  collision_reward: -5
  high_speed_reward: 1
  arrived_reward: 1
  reward_speed_range:
  - 7.0
  - 9.0
  normalize_reward: false
  offroad_terminal: false
algo:
- a2c
- a2c
- a2c
episodes: 250
timesteps: null
seed: 5
hyperparams:
  a2c:
    learning_rate: 0.0007
    n_steps: 64
    gamma: 0.8
    gae_lambda: 0.95
    ent_coef: 0.0
    max_grad_norm: 0.5
extractor: {}
tag: ''
crash_penalty: 0.0
ttc_penalty: 0.0
ttc_threshold: 2.0
agents:
- agent: agent_0
  algo: a2c
  seed: 5
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0007
    n_steps: 64
    gamma: 0.8
    gae_lambda: 0.95
    ent_coef: 0.0
    max_grad_norm: 0.5
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_1
  algo: a2c
  seed: 6
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0007
    n_steps: 64
    gamma: 0.8
    gae_lambda: 0.95
    ent_coef: 0.0
    max_grad_norm: 0.5
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
- agent: agent_2
  algo: a2c
  seed: 7
  policy: MlpPolicy
  kwargs:
    learning_rate: 0.0007
    n_steps: 64
    gamma: 0.8
    gae_lambda: 0.95
    ent_coef: 0.0
    max_grad_norm: 0.5
    policy_kwargs:
      features_extractor_class: ind_sb3.features.KinematicsCNN
      features_extractor_kwargs:
        n_filters: 64
        kernel_size: 2
        features_dim: 64
        negative_slope: 0.01
      net_arch: []
