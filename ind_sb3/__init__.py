"""Independent multi-agent learners on highway-env, one Stable-Baselines3 model per vehicle."""
