"""Results: what runs produce and how they are reported.

* :mod:`~ind_sb3.results.run_paths`: every path inside a run folder, and the folder's name;
* :mod:`~ind_sb3.results.run_folder`: a training run's folder and its files (:class:`RunFolder`), provenance;
* :mod:`~ind_sb3.results.atomic`: the one atomic write every file replaced by ind_sb3 goes through;
* :mod:`~ind_sb3.results.hashes`: the two hashes of an experiment (a setup's identity, what ``--resume`` checks);
* :mod:`~ind_sb3.results.metrics`: per-agent episode records and the one list of evaluation metrics;
* :mod:`~ind_sb3.results.stats`: IQM, stratified-bootstrap intervals, probability of improvement (rliable's);
* :mod:`~ind_sb3.results.schema`: a leaderboard row's columns and identity, the board format's versions and
  migrations;
* :mod:`~ind_sb3.results.board_io`: locked, atomic appends and validated reads of board CSVs;
* :mod:`~ind_sb3.results.provenance`: what an older row was made from, for migrations;
* :mod:`~ind_sb3.results.ranking`: comparable sets, summaries over seeds, probability of improvement per set;
* :mod:`~ind_sb3.results.markdown`: the boards' markdown tables;
* :mod:`~ind_sb3.results.readme`: the README's tables, generated from the boards;
* :mod:`~ind_sb3.results.plots`: a board's figures (intervals, learning curves across seeds);
* :mod:`~ind_sb3.results.run_files`: finding and reading the run folders a board's rows point to;
* :mod:`~ind_sb3.results.run_results`: held-out learning curves and per-agent results from those run folders;
* :mod:`~ind_sb3.results.learning_curve`: a run folder's own ``learning_curve.png``.

Nothing is imported here: training processes import :mod:`~ind_sb3.results.metrics` without pandas or matplotlib.
"""
