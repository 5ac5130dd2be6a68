policy: idqn
eval_seed: 6
episodes: 100
seeds: 1060000..
summary:
  agent_0:
    score: 107.26823329310854
    avg_reward: 0.8141633187432146
    length: 131.89
    crash_rate: 0.57
    spawn_crash_rate: 0.0
    success_rate: 0.41
    mean_speed: 9.994194133056832
    distance: 263.3536893192224
    right_lane_share: 0.38656860465116283
    algo: dqn
  agent_1:
    score: 144.4378270895905
    avg_reward: 0.8223059224421598
    length: 173.44
    crash_rate: 0.32
    spawn_crash_rate: 0.0
    success_rate: 0.63
    mean_speed: 9.998574761677071
    distance: 346.55408010981665
    right_lane_share: 0.6194427244582044
    algo: dqn
  agent_2:
    score: 140.3549370326994
    avg_reward: 0.8173513722956147
    length: 170.76
    crash_rate: 0.28
    spawn_crash_rate: 0.0
    success_rate: 0.59
    mean_speed: 9.998150755394615
    distance: 341.13227400055143
    right_lane_share: 0.5285694374586127
    algo: dqn
  joint:
    score: 130.68699913846615
    avg_reward: 0.817940204493663
    length: 158.69666666666666
    crash_rate: 0.3899999999999999
    spawn_crash_rate: 0.0
    success_rate: 0.5433333333333333
    mean_speed: 9.996973216709508
    distance: 317.01334780986343
    right_lane_share: 0.5115269221893266
    score_std: 35.96285270641794
    episodes: 100
crashes:
  traffic ahead:
    agent_0: 45
    agent_1: 3
    agent_2: 8
  agent beside:
    agent_0: 0
    agent_1: 17
    agent_2: 10
  traffic beside:
    agent_0: 11
    agent_1: 4
    agent_2: 3
  agent ahead:
    agent_0: 1
    agent_1: 8
    agent_2: 7
