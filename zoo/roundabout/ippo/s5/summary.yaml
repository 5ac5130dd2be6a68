experiment: roundabout
config_hash: a003e1f8b543
interrupted: false
episodes: 300
env_steps: 3201
agent_timesteps:
  agent_0: 2600
  agent_1: 2929
  agent_2: 2803
wall_time_s: 175.11
steps_per_s: 18.28
