experiment: paper
config_hash: d174d8376811
interrupted: false
episodes: 1000
env_steps: 37998
agent_timesteps:
  agent_0: 24603
  agent_1: 27302
  agent_2: 28424
wall_time_s: 1371.94
steps_per_s: 27.7
