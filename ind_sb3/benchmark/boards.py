"""Where a cell's rows go, and which cells are on their board already.

A cell that trains for its experiment YAML's own budget and is evaluated on the default 100 episodes goes to the
experiment's board, ``<leaderboards>/<experiment>.csv``; any other cell to a board of its own,
``<leaderboards>/<experiment>__ep<N>__eval<M>.csv`` (only the parts that differ), so that a quick check never lands
in the experiment's committed board. ``--leaderboard FILE`` names the board instead. A board with an ``eval<M>``
part is a quick check's: the checkout's ``.gitignore`` leaves it out of git (``/leaderboards/*__eval[0-9]*``), while
a board of another training budget at the default evaluation (``light_traffic__ep3000.csv``) is committed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ind_sb3.benchmark.cells import Cell, cell_experiment, cell_identity
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES
from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.schema import budget_board_part, format_budget, row_identity


def _differences(cell: Cell) -> list[tuple[str, str]]:
    """How a cell's settings differ from its experiment's own: (board-name part, explanation) pairs."""
    exp = cell_experiment(cell)
    own = cell_experiment(dataclasses.replace(cell, episodes=None, timesteps=None))
    differences = []
    if (exp.episodes, exp.timesteps) != (own.episodes, own.timesteps):
        differences.append(
            (
                budget_board_part(exp.episodes, exp.timesteps),
                f"training budget {format_budget(exp.episodes, exp.timesteps)} instead of the experiment's "
                f"{format_budget(own.episodes, own.timesteps)}",
            )
        )
    if cell.eval_episodes != DEFAULT_EVAL_EPISODES:
        differences.append(
            (
                f"eval{cell.eval_episodes}",
                f"{cell.eval_episodes} evaluation episodes instead of {DEFAULT_EVAL_EPISODES}",
            )
        )
    return differences


def board_path(cell: Cell, leaderboards: str | Path, leaderboard: str | Path | None = None) -> Path:
    """The leaderboard CSV a cell's row goes to.

    ``leaderboard`` if given; else ``<leaderboards>/<experiment>.csv`` for the experiment YAML's own budget and
    the default evaluation episodes, or ``<leaderboards>/<experiment>__ep<N>__eval<M>.csv`` (``ts<N>`` for a
    timesteps budget; only the parts that differ from the experiment's) for other settings, so that a short
    check never lands in the experiment's own board.
    """
    if leaderboard is not None:
        return Path(leaderboard)
    parts = [cell.experiment, *(part for part, _ in _differences(cell))]
    return Path(leaderboards) / ("__".join(parts) + ".csv")


def board_reason(cell: Cell, explicit: bool) -> str:
    """Why a cell's rows go to its board, for the message printed before the cells run."""
    if explicit:
        return "named by --leaderboard"
    reasons = [reason for _, reason in _differences(cell)]
    if not reasons:
        return f"the board of {cell.config_path}"
    quick = ""
    if cell.eval_episodes != DEFAULT_EVAL_EPISODES:
        quick = "; a quick check's board, git-ignored in the checkout's leaderboards/ (.gitignore)"
    return "; ".join(reasons) + f": not the board of {cell.config_path}{quick}; --leaderboard FILE chooses the board"


def finished_cells(cells: Sequence[Cell], leaderboards: str | Path, leaderboard: str | Path | None = None) -> set[Cell]:
    """The cells whose row is already on their board: same :func:`ind_sb3.results.schema.row_identity`."""
    done: set[Cell] = set()
    on_board: dict[Path, set[tuple[Any, ...]]] = {}
    for cell in cells:
        path = board_path(cell, leaderboards, leaderboard)
        if not path.exists():
            continue
        if path not in on_board:
            on_board[path] = {row_identity(r) for r in read_leaderboard(path).to_dict("records")}
        if row_identity(cell_identity(cell, cell_experiment(cell))) in on_board[path]:
            done.add(cell)
    return done
