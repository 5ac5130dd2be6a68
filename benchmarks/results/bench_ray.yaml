script: bench_ray
command: python -m benchmarks.bench_ray --quick
date: '2026-12-22T07:26:27+00:00'
commit: ebd482fab63c3a06d6e5eb8a80fc30087a0c2b81-dirty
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
  - 4.25
  - 4.41
  - 4.14
  end:
  - 5.69
  - 5.39
  - 4.66
measurements:
- what: benchmark matrix (2 IDQN cells of 5 episodes), local pool, wall time with
    1 worker and 2
  reference: 96.48400850400003
  ours: 92.27723658000014
  unit: s
  ratio: 1.0455884038134673
  same_results: true
- what: the same matrix on a local 2-CPU Ray head, 1 cell at a time and 2
  reference: 109.12449890500011
  ours: 105.75159266000037
  unit: s
  ratio: 1.0318946141628702
  same_results: true
- what: 4 near-free cells, one local worker and one Ray CPU (Ray's overhead)
  reference: 12.655582389999836
  ours: 18.244796095999845
  unit: s
  ratio: 0.6936543616825929
  same_results: null
shares: {}
cell: {}
