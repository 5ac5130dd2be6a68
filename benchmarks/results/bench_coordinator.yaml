script: bench_coordinator
command: python -m benchmarks.bench_coordinator
date: '2026-12-22T07:05:07+00:00'
commit: d7c3cf4f0ed2a89facfa18129fa1d11d1d0cb1f9-dirty
machine:
  cpu: AMD EPYC/AVX2
  cores: 2
  platform: Linux-6.18.44-fc-v4990-x86_64-with-glibc2.36
  python: 3.11.7
  versions:
    highway-env: 1.12.1
    stable-baselines3: 2.9.2
    torch: 2.13.0+cpu
    numpy: 2.4.6
load_average:
  start:
  - 3.71
  - 3.77
  - 3.05
  end:
  - 4.87
  - 4.2
  - 3.39
measurements:
- what: one-agent DQN training, SB3 `learn()` and the coordinator's `train()` on the
    same env, 600 steps (wall-clock)
  reference: 23.83124218654482
  ours: 24.68886686112891
  unit: steps/s
  ratio: 1.041539018895915
  same_results: true
- what: one-agent DQN training, SB3 `learn()` and the coordinator's `train()` on the
    same env, 600 steps (CPU time)
  reference: 53.18871758587585
  ours: 55.57700534381442
  unit: steps/s
  ratio: 1.0445917049197484
  same_results: true
- what: one-agent PPO training, SB3 `learn()` and the coordinator's `train()` on the
    same env, 1024 steps (wall-clock)
  reference: 30.563135017294492
  ours: 25.37714208829495
  unit: steps/s
  ratio: 0.830413093789684
  same_results: true
- what: one-agent PPO training, SB3 `learn()` and the coordinator's `train()` on the
    same env, 1024 steps (CPU time)
  reference: 67.46985395713337
  ours: 62.279374318652934
  unit: steps/s
  ratio: 0.9236885028900728
  same_results: true
shares: {}
cell: {}
