# The paper's setup in light traffic: density 1 spawns vehicles far enough apart that no agent crashes in the
# first step, so the score measures driving (speed, lane, avoiding collisions) rather than spawn luck.
name: light_traffic
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 1
  observation:
    type: Kinematics
    features: [presence, x, y, vx, vy, cos_h]
algo: dqn
episodes: 1000
seed: 0
