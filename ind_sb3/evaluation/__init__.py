"""Held-out evaluation: policies and baselines, the evaluation loop, videos, and evaluating run folders.

* :mod:`ind_sb3.evaluation.policies`: each agent's own SB3 model (:class:`ModelPolicy`) and the baselines
  (:data:`BASELINES`, the baseline registry);
* :mod:`ind_sb3.evaluation.loop`: evaluation seeds, :func:`evaluate_policy`, the summary of episode records;
* :mod:`ind_sb3.evaluation.video`: one panel per controlled vehicle, as an MP4;
* :mod:`ind_sb3.evaluation.runs`: a run folder's models or a baseline, evaluated into a folder of its settings.
* :mod:`ind_sb3.evaluation.heldout`: held-out learning curves during training (an evaluation schedule);

``python -m ind_sb3.evaluate`` is the command.
"""
