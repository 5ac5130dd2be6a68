policy: idqn
eval_seed: 5
episodes: 100
seeds: 1050000..
summary:
  agent_0:
    score: 24.677089663590312
    avg_reward: 0.6666710202896708
    length: 28.19
    crash_rate: 0.31
    spawn_crash_rate: 0.23
    success_rate: 0.69
    mean_speed: 20.76603548271122
    distance: 689.9512227343604
    right_lane_share: 0.40025000000000005
    algo: dqn
  agent_1:
    score: 22.66297534910421
    avg_reward: 0.5930049252851584
    length: 24.84
    crash_rate: 0.39
    spawn_crash_rate: 0.35
    success_rate: 0.61
    mean_speed: 20.72929660364945
    distance: 671.7061812643132
    right_lane_share: 0.5449999999999999
    algo: dqn
  agent_2:
    score: 28.436480001098253
    avg_reward: 0.7180620000274561
    length: 29.86
    crash_rate: 0.26
    spawn_crash_rate: 0.26
    success_rate: 0.74
    mean_speed: 23.989711074887364
    distance: 863.8361684825416
    right_lane_share: 0.32575000000000004
    algo: dqn
  joint:
    score: 25.25884833793093
    avg_reward: 0.6592459818674282
    length: 27.63
    crash_rate: 0.31999999999999995
    spawn_crash_rate: 0.27999999999999997
    success_rate: 0.6800000000000002
    mean_speed: 21.82834772041601
    distance: 741.8311908270717
    right_lane_share: 0.42366666666666675
    score_std: 10.011908262425498
    episodes: 100
crashes:
  spawn:
    agent_0: 23
    agent_1: 35
    agent_2: 26
  traffic ahead:
    agent_0: 4
    agent_1: 4
    agent_2: 0
  traffic beside:
    agent_0: 4
    agent_1: 0
    agent_2: 0
