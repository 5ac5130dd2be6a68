experiment: light_traffic
config_hash: f541b5f0cb5a
interrupted: false
episodes: 1000
env_steps: 40000
agent_timesteps:
  agent_0: 39409
  agent_1: 39576
  agent_2: 39925
wall_time_s: 1690.12
steps_per_s: 23.67
