"""What a board row was made from, for migrations that need more than the row's cells: its env config.

An older row's success rate, for example, follows from its crash rate only on some envs
(:mod:`ind_sb3.results.schema`). The env config is taken, in this order, from

1. the row's run folder, ``config.yaml`` (written by every run), when the folder is here;
2. the experiment YAML under ``<project root>/experiments/`` that gives the row's identity again, config hash
   included (:func:`ind_sb3.benchmark.cells.row_experiment`): equal hashes mean equal resolved configs.

When neither says it for sure, nothing is derived.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ind_sb3.results.run_files import run_file
from ind_sb3.results.run_paths import INSIDE


class BoardProvenance:
    """:class:`ind_sb3.results.schema.RowProvenance` for the rows of one board file.

    :param board: The board; relative run dirs and ``experiments/`` are looked up from its parent's parent (the
        project root of ``<root>/leaderboards/<name>.csv``).
    """

    def __init__(self, board: str | Path) -> None:
        self.root = Path(board).resolve().parent.parent
        self._experiments: dict[tuple[str, ...], tuple[str, Mapping[str, Any]] | None] = {}

    def env_of(self, row: Mapping[str, str]) -> tuple[str, Mapping[str, Any]] | None:
        """The env id and full env config of the row's run, or ``None`` when it cannot be known for sure.

        :param row: The row's text cells (``train_budget`` included).
        :returns: ``(env_id, env config)`` or ``None``.
        """
        config_yaml = run_file(row.get("run_dir", ""), self.root, INSIDE.config)
        if config_yaml is not None:
            try:
                data = yaml.safe_load(config_yaml.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, yaml.YAMLError):
                data = None
            if isinstance(data, dict) and isinstance(data.get("env"), dict) and "env_id" in data:
                return str(data["env_id"]), data["env"]
        experiments = self.root / "experiments"
        if not experiments.is_dir():
            return None
        key = tuple(str(row.get(c, "")) for c in ("experiment", "algo", "seed", "train_budget", "config_hash"))
        if key not in self._experiments:
            # Upward on purpose, and only for an older board: the benchmark's cells know which YAML made a row.
            from ind_sb3.benchmark.cells import row_experiment

            exp = row_experiment(row, experiments)
            self._experiments[key] = None if exp is None else (exp.env_id, exp.env)
        return self._experiments[key]

    def road_of(self, row: Mapping[str, str]) -> tuple[str, str] | None:
        """The ``rules`` and ``road_hash`` cells of the row's run (:func:`ind_sb3.benchmark.cells.cell_identity`'s), or
        ``None`` when its env config cannot be known for sure (:meth:`env_of`).

        :param row: The row's text cells (``train_budget`` included).
        :returns: ``(rules, road_hash)`` or ``None``.
        """
        env = self.env_of(row)
        if env is None:
            return None
        # Only for an older board: upward on purpose (the benchmark's cells), and highway-env is slow to import.
        from ind_sb3.benchmark.cells import rules_cell
        from ind_sb3.envs.scenarios import road_hash  # lazy: highway-env, for migrations that add these cells

        env_id, config = env
        return rules_cell(str(row.get("algo", "")), config), road_hash(env_id, config)
