experiment: merge
config_hash: d81f84cad0d9
interrupted: false
episodes: 300
env_steps: 4474
agent_timesteps:
  agent_0: 4028
  agent_1: 3662
  agent_2: 3188
wall_time_s: 145.25
steps_per_s: 30.8
