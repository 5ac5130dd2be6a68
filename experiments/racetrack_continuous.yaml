# highway-env's two-lane circuit (racetrack-v0) with highway-env's own continuous steering (ContinuousAction, its
# racetrack default: longitudinal false, lateral true, a steering angle in [-1, 1] x 45 degrees, the speed held at
# the lane's 10 m/s), for continuous learners: SAC, TD3, DDPG, and the actor-critic on-policy ones (PPO, A2C, TRPO,
# RecurrentPPO) with a Gaussian policy. Everything else is racetrack.yaml's (three learning vehicles, one IDM car,
# 40 s episodes, Kinematics with the lane offsets), so the rows sit beside the discrete racetrack rows: each agent's
# own reward (lane centering, the norm of its own steering, collision, on-road) and its own end (a crash or leaving
# the track).
name: racetrack_continuous
env_id: racetrack-v0
env:
  controlled_vehicles: 3
  other_vehicles: 1
  duration: 40
  observation:
    type: Kinematics
    features: [presence, x, y, vx, vy, cos_h, sin_h, lat_off, ang_off]
  # No options: highway-env's racetrack ones (steering only).
  action:
    type: ContinuousAction
# Independent SAC, one model per agent, with ind_sb3's defaults (ind_sb3/learners/algorithms/sac.yml).
algo: sac
# 20,000 steps per model (SB3's learn(total_timesteps)): SAC and TD3 learn a continuous policy from a replay, and a
# few dozen short early episodes (off the track at the first curve) would leave them a few thousand transitions.
timesteps: 20000
seed: 0
