policy: iqrdqn
eval_seed: 0
episodes: 100
seeds: 1000000..
summary:
  agent_0:
    score: 11.956795772362316
    avg_reward: 0.8101963717326227
    length: 14.69
    crash_rate: 0.55
    spawn_crash_rate: 0.0
    success_rate: 0.45
    mean_speed: 20.243985572882977
    distance: 303.8530850549641
    right_lane_share: 0.7541564415976179
    algo: qrdqn
  agent_1:
    score: 11.674359435338456
    avg_reward: 0.784550046503069
    length: 14.87
    crash_rate: 0.13
    spawn_crash_rate: 0.0
    success_rate: 0.87
    mean_speed: 19.916758591331064
    distance: 296.9429659574023
    right_lane_share: 0.6708095238095239
    algo: qrdqn
  agent_2:
    score: 10.436738530152972
    avg_reward: 0.7498412969997292
    length: 13.95
    crash_rate: 0.38
    spawn_crash_rate: 0.0
    success_rate: 0.62
    mean_speed: 20.386117773706566
    distance: 290.17434731546047
    right_lane_share: 0.0
    algo: qrdqn
  joint:
    score: 11.355964579284581
    avg_reward: 0.7815292384118072
    length: 14.50333333333333
    crash_rate: 0.35333333333333344
    spawn_crash_rate: 0.0
    success_rate: 0.6466666666666666
    mean_speed: 20.182287312640202
    distance: 296.9901327759423
    right_lane_share: 0.474988655135714
    score_std: 0.8499663750200226
    episodes: 100
crashes:
  traffic ahead:
    agent_0: 52
    agent_1: 7
    agent_2: 25
  agent beside:
    agent_0: 2
    agent_1: 0
    agent_2: 12
  traffic beside:
    agent_0: 1
    agent_1: 6
    agent_2: 1
