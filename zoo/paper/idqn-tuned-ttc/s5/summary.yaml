experiment: paper
config_hash: 08473d2a71b5
interrupted: false
episodes: 1000
env_steps: 30556
agent_timesteps:
  agent_0: 12791
  agent_1: 17846
  agent_2: 21943
wall_time_s: 949.53
steps_per_s: 32.18
