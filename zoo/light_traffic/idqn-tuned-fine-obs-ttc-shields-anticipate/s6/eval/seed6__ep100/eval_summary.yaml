policy: idqn
eval_seed: 6
episodes: 100
seeds: 1060000..
summary:
  agent_0:
    score: 38.15136101825243
    avg_reward: 0.9581001833577558
    length: 39.77
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.1073312765794
    distance: 1157.463709226198
    right_lane_share: 0.4317499999999999
    algo: dqn
  agent_1:
    score: 38.52961860131676
    avg_reward: 0.9701246726823882
    length: 39.67
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.553558213207353
    distance: 1170.7191592545685
    right_lane_share: 0.5486785714285713
    algo: dqn
  agent_2:
    score: 38.971391626727616
    avg_reward: 0.9800528621351222
    length: 39.67
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.56601251710015
    distance: 1173.399132811665
    right_lane_share: 0.8025
    algo: dqn
  joint:
    score: 38.55079041543227
    avg_reward: 0.9694259060584222
    length: 39.70333333333333
    crash_rate: 0.01
    spawn_crash_rate: 0.0
    success_rate: 0.99
    mean_speed: 29.408967335628983
    distance: 1167.1940004308103
    right_lane_share: 0.5943095238095238
    score_std: 2.528368604956796
    episodes: 100
crashes:
  traffic ahead:
    agent_0: 1
    agent_1: 0
    agent_2: 1
  traffic beside:
    agent_0: 0
    agent_1: 1
    agent_2: 0
