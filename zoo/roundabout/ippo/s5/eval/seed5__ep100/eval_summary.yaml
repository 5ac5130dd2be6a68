policy: ippo
eval_seed: 5
episodes: 100
seeds: 1050000..
summary:
  agent_0:
    score: 9.166666666666666
    avg_reward: 0.8333333333333331
    length: 11.0
    crash_rate: 0.0
    spawn_crash_rate: 0.0
    success_rate: 0.0
    mean_speed: 0.14989818887477058
    distance: 4.781426966194176
    right_lane_share: 1.0
    algo: ppo
  agent_1:
    score: 9.958333333333334
    avg_reward: 0.9123737373737376
    length: 10.9
    crash_rate: 0.04
    spawn_crash_rate: 0.0
    success_rate: 0.96
    mean_speed: 7.99639164983165
    distance: 86.65017550166516
    right_lane_share: 1.0
    algo: ppo
  agent_2:
    score: 10.238333333333333
    avg_reward: 0.9761111111111112
    length: 10.32
    crash_rate: 0.09
    spawn_crash_rate: 0.0
    success_rate: 0.91
    mean_speed: 15.711109010340593
    distance: 158.24279052609782
    right_lane_share: 1.0
    algo: ppo
  joint:
    score: 9.787777777777778
    avg_reward: 0.9072727272727275
    length: 10.74
    crash_rate: 0.04333333333333333
    spawn_crash_rate: 0.0
    success_rate: 0.6233333333333333
    mean_speed: 7.952466283015674
    distance: 83.22479766465239
    right_lane_share: 1.0
    score_std: 0.8392654553546751
    episodes: 100
crashes:
  traffic beside:
    agent_0: 0
    agent_1: 2
    agent_2: 8
  traffic ahead:
    agent_0: 0
    agent_1: 2
    agent_2: 1
