experiment: paper
config_hash: 08473d2a71b5
interrupted: false
episodes: 1000
env_steps: 31566
agent_timesteps:
  agent_0: 13349
  agent_1: 15782
  agent_2: 23718
wall_time_s: 1088.07
steps_per_s: 29.01
