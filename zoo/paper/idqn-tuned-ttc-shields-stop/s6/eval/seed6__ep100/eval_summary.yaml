policy: idqn
eval_seed: 6
episodes: 100
seeds: 1060000..
summary:
  agent_0:
    score: 23.950537928715267
    avg_reward: 0.6539402127325745
    length: 26.62
    crash_rate: 0.35
    spawn_crash_rate: 0.23
    success_rate: 0.65
    mean_speed: 20.954163757816445
    distance: 680.085232322861
    right_lane_share: 0.48499999999999993
    algo: dqn
  agent_1:
    score: 28.01424300988911
    avg_reward: 0.7265857653525757
    length: 30.4
    crash_rate: 0.25
    spawn_crash_rate: 0.21
    success_rate: 0.75
    mean_speed: 23.08489539609707
    distance: 820.9001507103872
    right_lane_share: 0.44499999999999995
    algo: dqn
  agent_2:
    score: 28.783095786643507
    avg_reward: 0.7275940613327547
    length: 29.86
    crash_rate: 0.26
    spawn_crash_rate: 0.26
    success_rate: 0.74
    mean_speed: 24.18140386263477
    distance: 866.0224358004343
    right_lane_share: 0.69075
    algo: dqn
  joint:
    score: 26.91595890841597
    avg_reward: 0.7027066798059681
    length: 28.96
    crash_rate: 0.2866666666666666
    spawn_crash_rate: 0.23333333333333328
    success_rate: 0.7133333333333334
    mean_speed: 22.740154338849425
    distance: 789.0026062778942
    right_lane_share: 0.54025
    score_std: 9.505896113593774
    episodes: 100
crashes:
  spawn:
    agent_0: 23
    agent_1: 21
    agent_2: 26
  traffic ahead:
    agent_0: 9
    agent_1: 2
    agent_2: 0
  traffic beside:
    agent_0: 3
    agent_1: 2
    agent_2: 0
