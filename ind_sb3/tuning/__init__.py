"""Optuna tuning of the independent learners, one concept per module (``python -m ind_sb3.tune`` is its CLI).

- :mod:`~ind_sb3.tuning.settings`: :class:`~ind_sb3.tuning.settings.TuneSettings` and the shared constants
- :mod:`~ind_sb3.tuning.storage`: storage URLs, opening the storage, the PostgreSQL creation lock
- :mod:`~ind_sb3.tuning.study`: sampler, pruner, evaluation points, creating or resuming the study, its budget,
  the release of dead workers' trials
- :mod:`~ind_sb3.tuning.objective`: one trial (sampling, training with evaluations, pruning, divergence)
- :mod:`~ind_sb3.tuning.workers`: workers in this process, in worker processes, or as Ray tasks
- :mod:`~ind_sb3.tuning.report`: ``trials.csv`` and plots, the export of the best trial, the summary

Imports go one way: ``tune`` -> ``workers`` -> ``objective`` -> ``study`` -> ``storage`` -> ``settings``;
``report`` needs only ``storage`` and ``settings``.
"""
