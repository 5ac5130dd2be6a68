experiment: light_traffic
config_hash: f541b5f0cb5a
interrupted: false
episodes: 1000
env_steps: 39969
agent_timesteps:
  agent_0: 39313
  agent_1: 39650
  agent_2: 39655
wall_time_s: 1680.85
steps_per_s: 23.78
