# highway-env's four-way crossing (intersection-v0) with three learning vehicles entering from three sides,
# each with its own reward (speed, collision, arrival) and its own end: a crash or its arrival at its exit.
name: intersection
env_id: intersection-v0
env:
  # Three agents (south, west and north entries): every pair can meet in the crossing; at most four fit.
  controlled_vehicles: 3
  # A random exit per agent (left, straight or right), so the policy must handle every turn.
  destination: null
  # highway-env's own traffic (10 vehicles at the start, a new one with probability 0.6 after each step) and
  # 13 s episodes at one decision per second, kept so that results compare with highway-env's single agent.
  initial_vehicle_count: 10
  spawn_probability: 0.6
  duration: 13
  # The intersection's own Kinematics defaults (15 vehicles, absolute coordinates, heading cosine and sine).
  observation:
    type: Kinematics
  # highway-env's default for the crossing: speed only (SLOWER, IDLE, FASTER), the route steers.
  action:
    type: DiscreteMetaAction
# Independent DQN, one model per agent, with ind_sb3's defaults (the boards' learners).
algo: dqn
# A short budget in shared episodes, so that the board's learners and seeds fit in well under an hour on 2 cores.
# At this budget the learners are early in training (see the README's reading of the board); `--episodes 600`
# puts longer runs on a board of their own.
episodes: 250
seed: 0
