experiment: paper
config_hash: d174d8376811
interrupted: false
episodes: 1000
env_steps: 38296
agent_timesteps:
  agent_0: 24304
  agent_1: 27355
  agent_2: 29181
wall_time_s: 1238.92
steps_per_s: 30.91
