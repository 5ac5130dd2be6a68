script: bench_memory
command: python -m benchmarks.bench_memory
date: '2026-12-22T07:07:16+00:00'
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
  - 4.87
  - 4.2
  - 3.39
  end:
  - 6.43
  - 5.01
  - 3.79
measurements:
- what: 3-agent DQN replay buffers, size 15,000 (ind_sb3) and SB3's default 1,000,000
  reference: 247.955322265625
  ours: 3.719329833984375
  unit: MiB per agent
  ratio: 66.66666666666667
  same_results: null
- what: peak RSS of a 3-agent DQN run of 30 episodes with those buffers (untouched
    pages stay out)
  reference: 403.90234375
  ours: 406.0859375
  unit: MiB
  ratio: 0.994622828449951
  same_results: null
shares: {}
cell: {}
