"""The benchmark: (experiment x method x seed) cells, trained and evaluated into leaderboard rows.

* :mod:`ind_sb3.benchmark.cells`: a cell, its validated experiment and its row's identity, and back from a row to
  the experiment YAML that made it;
* :mod:`ind_sb3.benchmark.boards`: the board a cell's rows go to, and the cells already on it;
* :mod:`ind_sb3.benchmark.row`: a cell's rows, made in a worker process or in a Ray task;
* :mod:`ind_sb3.benchmark.runner`: cells run on local workers or a Ray cluster, rows appended by the driver;
* :mod:`ind_sb3.benchmark.cli`: the command, ``python -m ind_sb3.benchmark`` (its ``--help`` says how to use it).
"""

from ind_sb3.benchmark.cli import main

__all__ = ["main"]
