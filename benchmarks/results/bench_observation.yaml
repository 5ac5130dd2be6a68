script: bench_observation
command: python -m benchmarks.bench_observation
date: '2026-12-22T06:58:45+00:00'
commit: 45fca2358fea4dccf0f3992b3115320514d2243e-dirty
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
  - 3.62
  - 4.06
  - 3.01
  end:
  - 3.41
  - 3.97
  - 3.01
measurements:
- what: Kinematics observation, 3 agents, per env step (wall-clock)
  reference: 42.436016816672385
  ours: 1.17725360333831
  unit: ms
  ratio: 36.046623001482075
  same_results: true
