# The paper's setup (Abi Hana, "Multi-Agent Reinforcement Learning Benchmark on Highway Environment for
# Autonomous Driving"): 3 autonomous vehicles among 10 human-driven vehicles at density 5 on highway-v0,
# Kinematics observation [presence, x, y, vx, vy, cos_h], discrete meta-actions, 1000 training episodes.
# At this density vehicles spawn about one car length apart, so some agents crash in the first step whatever they
# do (spawn crashes).
name: paper
env_id: highway-v0
env:
  controlled_vehicles: 3
  vehicles_count: 10
  vehicles_density: 5
  observation:
    type: Kinematics
    features: [presence, x, y, vx, vy, cos_h]
  action:
    type: DiscreteMetaAction
algo: dqn
episodes: 1000
seed: 0
