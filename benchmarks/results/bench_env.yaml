script: bench_env
command: python -m benchmarks.bench_env
date: '2026-12-22T06:58:16+00:00'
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
  - 3.91
  - 4.21
  - 2.93
  end:
  - 3.68
  - 4.08
  - 3.01
measurements:
- what: env steps/s, paper setup, same seeds and actions (CPU time)
  reference: 17.892046286766682
  ours: 84.48861190432032
  unit: steps/s
  ratio: 4.739006184583247
  same_results: true
- what: of which the simulation step alone (`fast_sim`; env steps/s without and with
    it)
  reference: 28.177932462497072
  ours: 84.48861190432032
  unit: steps/s
  ratio: 2.998396423043776
  same_results: true
- what: of which `fast_sim`'s batched collision tests (env steps/s without and with
    them)
  reference: 56.143928268866105
  ours: 84.48861190432032
  unit: steps/s
  ratio: 1.5102348663917151
  same_results: true
- what: collision checks per frame, 105 recorded paper-setup road states (CPU time)
  reference: 1017.2534666666809
  ours: 318.32738095233924
  unit: us
  ratio: 3.183328077042153
  same_results: true
- what: the same, batched tests over `fast_sim` with highway-env's polygon test
  reference: 667.5894190476719
  ours: 318.32738095233924
  unit: us
  ratio: 2.1525357168236208
  same_results: true
