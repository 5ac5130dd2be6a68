experiment: light_traffic
config_hash: 5d87a9c60c10
interrupted: false
episodes: 1000
env_steps: 38779
agent_timesteps:
  agent_0: 31705
  agent_1: 31338
  agent_2: 36042
wall_time_s: 1223.55
steps_per_s: 31.69
