policy: idqn
eval_seed: 5
episodes: 100
seeds: 1050000..
summary:
  agent_0:
    score: 37.368620804412906
    avg_reward: 0.9592678814503758
    length: 38.68
    crash_rate: 0.04
    spawn_crash_rate: 0.0
    success_rate: 0.96
    mean_speed: 29.22435209834984
    distance: 1134.1627667312189
    right_lane_share: 0.49083333333333334
    algo: dqn
  agent_1:
    score: 38.452725154277495
    avg_reward: 0.9666525598618986
    length: 39.63
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.535846768465053
    distance: 1172.0129225648548
    right_lane_share: 0.38983333333333325
    algo: dqn
  agent_2:
    score: 39.00360049695805
    avg_reward: 0.9809294425829138
    length: 39.62
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.69246913399188
    distance: 1174.8677339082913
    right_lane_share: 0.82025
    algo: dqn
  joint:
    score: 38.27498215188282
    avg_reward: 0.9689499612983958
    length: 39.31
    crash_rate: 0.019999999999999997
    spawn_crash_rate: 0.0
    success_rate: 0.98
    mean_speed: 29.484222666935597
    distance: 1160.3478077347881
    right_lane_share: 0.5669722222222222
    score_std: 3.6314636420404627
    episodes: 100
crashes:
  traffic beside:
    agent_0: 2
    agent_1: 1
    agent_2: 1
  traffic ahead:
    agent_0: 2
    agent_1: 0
    agent_2: 0
