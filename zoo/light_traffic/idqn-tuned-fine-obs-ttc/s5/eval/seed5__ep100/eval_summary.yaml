policy: idqn
eval_seed: 5
episodes: 100
seeds: 1050000..
summary:
  agent_0:
    score: 34.82120530174346
    avg_reward: 0.9456646840928884
    length: 36.37
    crash_rate: 0.13
    spawn_crash_rate: 0.0
    success_rate: 0.87
    mean_speed: 29.60262240796981
    distance: 1081.7164451076064
    right_lane_share: 0.21748946648317358
    algo: dqn
  agent_1:
    score: 34.64702073089545
    avg_reward: 0.9485363188116306
    length: 35.52
    crash_rate: 0.14
    spawn_crash_rate: 0.0
    success_rate: 0.86
    mean_speed: 29.381347969947257
    distance: 1058.4739843983095
    right_lane_share: 0.6017869674185463
    algo: dqn
  agent_2:
    score: 38.54182716288421
    avg_reward: 0.9837003303948633
    length: 38.94
    crash_rate: 0.03
    spawn_crash_rate: 0.0
    success_rate: 0.97
    mean_speed: 29.848689805016765
    distance: 1161.923226745916
    right_lane_share: 0.8305
    algo: dqn
  joint:
    score: 36.00335106517437
    avg_reward: 0.9593004444331276
    length: 36.943333333333335
    crash_rate: 0.1
    spawn_crash_rate: 0.0
    success_rate: 0.9
    mean_speed: 29.610886727644615
    distance: 1100.7045520839438
    right_lane_share: 0.54992547796724
    score_std: 6.276221078184015
    episodes: 100
crashes:
  traffic ahead:
    agent_0: 6
    agent_1: 11
    agent_2: 2
  traffic beside:
    agent_0: 5
    agent_1: 3
    agent_2: 1
  traffic behind:
    agent_0: 2
    agent_1: 0
    agent_2: 0
