experiment: racetrack
config_hash: 5ac3bc2856c2
interrupted: false
episodes: 60
env_steps: 4057
agent_timesteps:
  agent_0: 2410
  agent_1: 1878
  agent_2: 3398
wall_time_s: 96.41
steps_per_s: 42.08
