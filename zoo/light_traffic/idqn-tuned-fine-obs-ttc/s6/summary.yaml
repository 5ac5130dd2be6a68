experiment: light_traffic
config_hash: 5d87a9c60c10
interrupted: false
episodes: 1000
env_steps: 38417
agent_timesteps:
  agent_0: 29240
  agent_1: 31656
  agent_2: 34176
wall_time_s: 1244.65
steps_per_s: 30.87
