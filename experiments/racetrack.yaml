# highway-env's two-lane circuit (racetrack-v0) with three learning vehicles that steer to keep their lane,
# each with its own reward (lane centering, steering effort, collision, on-road) and its own end (a crash or
# leaving the track).
name: racetrack
env_id: racetrack-v0
env:
  controlled_vehicles: 3
  # highway-env's default traffic: one IDM car besides the agents, who are each other's traffic.
  other_vehicles: 1
  # One lap (about 35 s at 10 m/s) passes every curve; the stock 300 s repeats the same curves eight times
  # and makes an episode (1500 decisions at 5 Hz) 7.5 times as long to simulate.
  duration: 40
  # Kinematics for the CNN, with the heading and the ego's lateral and angular offsets from its lane (what
  # the lane-centering reward depends on).
  observation:
    type: Kinematics
    features: [presence, x, y, vx, vy, cos_h, sin_h, lat_off, ang_off]
  # Steering only, as the stock ContinuousAction, quantised into five values over +-45 degrees (DQN needs a
  # discrete action set; the action term of the reward is that continuous value's norm).
  action:
    type: DiscreteAction
    longitudinal: false
    lateral: true
    actions_per_axis: 5
# Independent DQN, one model per agent, with ind_sb3's defaults (the boards' learners).
algo: dqn
# A short budget in shared episodes, so that the board's learners and seeds fit in well under an hour on 2 cores:
# episodes grow from a few steps (off the track at the first curve) to the full time limit as the agents learn to
# steer, the later episodes the longest. `--episodes 150` puts longer runs on a board of their own.
episodes: 60
seed: 0
