policy: ippo
eval_seed: 6
episodes: 100
seeds: 1060000..
summary:
  agent_0:
    score: 9.15
    avg_reward: 0.8324999999999997
    length: 10.99
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.0
    mean_speed: 0.15004808715530196
    distance: 4.7831442225858
    right_lane_share: 1.0
    algo: ppo
  agent_1:
    score: 10.038333333333334
    avg_reward: 0.9154761904761907
    length: 10.96
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 7.993232331338845
    distance: 87.13966918127034
    right_lane_share: 1.0
    algo: ppo
  agent_2:
    score: 10.273333333333333
    avg_reward: 0.9776388888888888
    length: 10.36
    crash_rate: 0.09
    spawn_crash_rate: 0.0
    success_rate: 0.91
    mean_speed: 15.64414224754053
    distance: 158.76616876886948
    right_lane_share: 1.0
    algo: ppo
  joint:
    score: 9.820555555555556
    avg_reward: 0.9085383597883598
    length: 10.77
    crash_rate: 0.03666666666666666
    spawn_crash_rate: 0.0
    success_rate: 0.6333333333333333
    mean_speed: 7.929140888678228
    distance: 83.56299405757518
    right_lane_share: 1.0
    score_std: 0.7950956024808743
    episodes: 100
crashes:
  traffic beside:
    agent_0: 0
    agent_1: 1
    agent_2: 8
  traffic ahead:
    agent_0: 1
    agent_1: 0
    agent_2: 0
  traffic behind:
    agent_0: 0
    agent_1: 0
    agent_2: 1
