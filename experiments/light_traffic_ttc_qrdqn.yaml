# Light traffic, independent QR-DQN (sb3-contrib's QRDQN) in the setting of experiments/light_traffic_ttc.yaml: the
# finer observation, the training-only close-call penalty (1.0 * (1 - ttc / 4) below 4 s of time to collision;
# README: Semantics, Training reward) and the DQN hyperparameters tuned for light traffic, with a distribution of
# returns (25 quantiles per action, ind_sb3/learners/algorithms/qrdqn.yml) in place of one Q-value. The two
# experiments differ only in the value head, so a board row of each tells what the distributional head adds to a
# learner without rules.
# Its base is light_traffic.yaml, not light_traffic_ttc.yaml: a base's keys are merged, never removed, so that
# chain would add its unused hyperparams.dqn and change this experiment's config hash. Below are
# light_traffic_fine_obs.yaml's features_range, the tuned set's values under qrdqn, its extractor and
# light_traffic_ttc.yaml's penalty.
# Benchmark: python -m ind_sb3.benchmark --config experiments/light_traffic_ttc_qrdqn.yaml --algos iqrdqn
# (board name iqrdqn-tuned-fine-obs-ttc on leaderboards/light_traffic.csv; results: docs/boards/light_traffic.md).
base: light_traffic.yaml
env:
  observation:
    features_range:
      x:
      - -100
      - 100
      y:
      - -16
      - 16
      vx:
      - -40
      - 40
      vy:
      - -40
      - 40
algo: qrdqn
hyperparams:
  qrdqn:
    learning_rate: 0.0006759587871691443
    buffer_size: 15000
    learning_starts: 200
    batch_size: 64
    gamma: 0.969167
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 1000
    exploration_fraction: 0.1932604009701222
    exploration_final_eps: 0.03310718276222811
    policy_kwargs:
      n_quantiles: 25
extractor:
  n_filters: 128
  kernel_size: 2
  features_dim: 64
  negative_slope: 0.01
ttc_penalty: 1.0
ttc_threshold: 4.0
tag: tuned-fine-obs-ttc
