"""The learners: one Stable-Baselines3 model per agent, and what drives and keeps them.

* :mod:`ind_sb3.learners.algorithms`: the algorithm registry (SB3 class, defaults as data, search space, board
  names); :mod:`ind_sb3.learners.agents`: resolving, validating and building each agent's model.
* :mod:`ind_sb3.learners.coordinator`: the round-robin coordinator, the only module relying on how SB3 drives a
  VecEnv; :mod:`ind_sb3.learners.training`: an experiment into models and episode records, into a run folder.
* :mod:`ind_sb3.learners.checkpoint`: atomic checkpoints and bit-exact resume; :mod:`ind_sb3.learners.shared`: the
  parameter-sharing baselines. Evaluations during training (the held-out curve, :mod:`ind_sb3.evaluation.heldout`)
  plug into the hooks of :mod:`ind_sb3.learners.training`: the learners never import the evaluation.

The CNN features extractor stays at :mod:`ind_sb3.features`: run folders record its import path in each agent's
SB3 kwargs, which are part of a run's config hash and of every saved model.
"""
