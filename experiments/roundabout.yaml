# roundabout-v0 for 3 learning vehicles entering from the south, west and east, each routed across the ring to
# the opposite exit (ind_sb3.envs.scenarios.roundabout), among highway-env's own traffic (three cars on the ring, one
# on the east access road). Each agent is rewarded with highway-env's roundabout reward for its own vehicle and
# action (meta-action speed, collision, lane change), is done when it crashes and is truncated at 11 s; success
# is leaving the ring by its exit uncrashed by then.
name: roundabout
env_id: roundabout-v0
env:
  # South, west and east entries: each agent's path passes another's entry.
  controlled_vehicles: 3
# Independent DQN learners by default, as in the highway experiments (the benchmark runs every method).
algo: dqn
# Training budget in shared episodes of 11 decisions (fewer when every agent crashes).
# A short budget, so that the board's learners and seeds fit in well under an hour on 2 cores. It is less than
# the highway experiments' 1000: at this budget the learners are early in training (see the README's reading of
# the board); `--episodes 1000` puts longer runs on a board of their own.
episodes: 300
# The run seed (agent i's model uses seed + i); the benchmark's --seeds replaces it.
seed: 0
