python: 3.11.7
ind_sb3: 0.1.0
stable_baselines3: 2.9.2
sb3_contrib: 2.9.2
highway_env: 1.12.1
gymnasium: 1.4.0
torch: 2.13.0+cpu
numpy: 2.4.6
pettingzoo: 1.27.0
supersuit: 3.11.0
optuna: 5.1.0
pandas: 3.1.2
cpu: AMD EPYC/AVX2
git_commit: 7c8844e0e67f8f4865b45504db0b8025dd261c66
