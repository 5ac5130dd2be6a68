# merge-v0 for 3 learning vehicles: one in each highway lane and one on the access ramp (ind_sb3.envs.scenarios.merge),
# among highway-env's own traffic (three cars on the highway, one merging from the ramp). Each agent is rewarded
# with highway-env's merge reward for its own vehicle and action (speed, lane, collision, lane change and the
# altruistic penalty for slow cars on the merging lane) and is done when it crashes or passes the merge (x > 370 m);
# success is passing it uncrashed.
name: merge
env_id: merge-v0
env:
  # One agent per lane on the highway and one on the ramp: the merge is negotiated between learners.
  controlled_vehicles: 3
  # The time limit the stock merge lacks (s): the slowest full run takes 17.5 s, so it only stops vehicles that stop.
  duration: 25
# Independent DQN learners by default, as in the highway experiments (the benchmark runs every method).
algo: dqn
# Training budget in shared episodes of 11 to 16 decisions each (longer as the agents learn not to crash).
# A short budget, so that the board's learners and seeds fit in well under an hour on 2 cores. It is less than
# the highway experiments' 1000: at this budget the learners are early in training (see the README's reading of
# the board); `--episodes 1000` puts longer runs on a board of their own.
episodes: 300
# The run seed (agent i's model uses seed + i); the benchmark's --seeds replaces it.
seed: 0
