experiment: racetrack
config_hash: 5ac3bc2856c2
interrupted: false
episodes: 60
env_steps: 4809
agent_timesteps:
  agent_0: 3259
  agent_1: 3689
  agent_2: 3446
wall_time_s: 171.56
steps_per_s: 28.03
