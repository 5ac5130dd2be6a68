script: bench_scaling
command: python -m benchmarks.bench_scaling --quick
date: '2026-12-22T07:18:24+00:00'
commit: b60e2af93d141b2c2321ca94e46b485af2d81bd3-dirty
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
  - 4.24
  - 4.68
  - 4.17
  end:
  - 4.42
  - 4.45
  - 4.15
measurements:
- what: benchmark matrix (2 IDQN cells of 5 episodes), wall time with 1 worker and
    2
  reference: 90.53501555499997
  ours: 68.68091611999989
  unit: s
  ratio: 1.318197552822627
  same_results: true
shares: {}
cell: {}
