experiment: intersection
config_hash: 7c368112910a
interrupted: false
episodes: 250
env_steps: 2516
agent_timesteps:
  agent_0: 2068
  agent_1: 2092
  agent_2: 2071
wall_time_s: 235.44
steps_per_s: 10.69
