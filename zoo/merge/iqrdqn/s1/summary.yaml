experiment: merge
config_hash: d81f84cad0d9
interrupted: false
episodes: 300
env_steps: 4545
agent_timesteps:
  agent_0: 4011
  agent_1: 3863
  agent_2: 3448
wall_time_s: 112.87
steps_per_s: 40.27
