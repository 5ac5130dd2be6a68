policy: idqn
eval_seed: 5
episodes: 100
seeds: 1050000..
summary:
  agent_0:
    score: 106.34522305328503
    avg_reward: 0.8076725783120099
    length: 132.8
    crash_rate: 0.61
    spawn_crash_rate: 0.0
    success_rate: 0.37
    mean_speed: 9.993719289803717
    distance: 265.2584834448726
    right_lane_share: 0.5114162555951403
    algo: dqn
  agent_1:
    score: 124.04572609832938
    avg_reward: 0.7641022740631249
    length: 161.43
    crash_rate: 0.24
    spawn_crash_rate: 0.0
    success_rate: 0.47
    mean_speed: 9.998491475552338
    distance: 322.40938663757197
    right_lane_share: 0.4828410853196313
    algo: dqn
  agent_2:
    score: 136.564444715255
    avg_reward: 0.7866920366472019
    length: 173.12
    crash_rate: 0.33
    spawn_crash_rate: 0.0
    success_rate: 0.58
    mean_speed: 9.998579317160614
    distance: 345.7723799407756
    right_lane_share: 0.5349907975940686
    algo: dqn
  joint:
    score: 122.31846462228981
    avg_reward: 0.7861556296741121
    length: 155.78333333333336
    crash_rate: 0.3933333333333333
    spawn_crash_rate: 0.0
    success_rate: 0.4733333333333333
    mean_speed: 9.996930027505558
    distance: 311.14675000773997
    right_lane_share: 0.5097493795029467
    score_std: 30.347711976204174
    episodes: 100
crashes:
  traffic ahead:
    agent_0: 36
    agent_1: 5
    agent_2: 10
  traffic beside:
    agent_0: 23
    agent_1: 3
    agent_2: 5
  agent beside:
    agent_0: 1
    agent_1: 9
    agent_2: 12
  agent ahead:
    agent_0: 1
    agent_1: 7
    agent_2: 6
