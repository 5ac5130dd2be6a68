experiment: roundabout
config_hash: a003e1f8b543
interrupted: false
episodes: 300
env_steps: 3237
agent_timesteps:
  agent_0: 2782
  agent_1: 3057
  agent_2: 2812
wall_time_s: 307.83
steps_per_s: 10.52
