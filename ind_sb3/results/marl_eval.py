"""Boards as marl-eval's raw data: the JSON structure of InstaDeep's ``marl-eval`` (Gorsane et al., 2022).

The structure is ``{environment: {task: {algorithm: {run: {step_k: {...}, "absolute_metrics": {...}}}}}}``, each
metric a list with one value per evaluation episode:

* environment: ``highway-env``; task: the board's experiment (with ``@road<hash>`` when a board holds several
  roads); algorithm: the board's algo, with ``+rules:<rules>`` for rows behind rules (a hybrid is another method
  than the same learner without rules); run: ``run_<seed>``.
* ``step_<k>``: the run's held-out learning curve (``evaluations.csv`` in its run folder), one step per
  evaluation, ``step_count`` the shared training episodes at it. Runs whose folders are not on this machine, and
  baselines, have none.
* ``absolute_metrics``: the row's final evaluation, per episode, from the run folder's
  ``eval/seed<s>__ep<n>/eval.csv``; without the folder, the board's own value of the run as a one-value list (its
  mean is the row's, so marl-eval's aggregates over runs are the board's).

Metrics: ``episode_return`` (the joint score: per episode, the agents' mean summed reward, the board's
``score``), ``crash_rate`` (per episode the share of agents that crashed) and ``success_rate``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ind_sb3.results.atomic import atomic_write_text
from ind_sb3.results.run_files import run_file, runs_root
from ind_sb3.results.run_paths import INSIDE

__all__ = ["EXPORT_FORMATS", "MARL_EVAL_METRICS", "marl_eval_data", "write_marl_eval"]

#: marl-eval metric name -> the episode record column it is the per-episode agent mean of.
MARL_EVAL_METRICS: dict[str, str] = {"episode_return": "score", "crash_rate": "crashed", "success_rate": "success"}

#: The board's column of each metric (for runs without their folder).
_BOARD_COLUMNS = {"episode_return": "score", "crash_rate": "crash_rate", "success_rate": "success_rate"}


def _per_episode(frame: pd.DataFrame) -> dict[str, list[float]]:
    """Each metric per episode, the mean over the agents of the episode."""
    out = {}
    for metric, column in MARL_EVAL_METRICS.items():
        values = frame[column].replace({"True": 1.0, "False": 0.0}).astype(float)
        out[metric] = [float(v) for v in values.groupby(frame["episode"]).mean().sort_index()]
    return out


def _run(row: pd.Series, root: Path | None) -> dict[str, Any]:
    run: dict[str, Any] = {}
    curve = run_file(row["run_dir"], root, INSIDE.evaluations)
    if curve is not None:
        frame = pd.read_csv(curve)
        for k, (episodes, group) in enumerate(sorted(frame.groupby("train_episodes"), key=lambda g: g[0])):
            run[f"step_{k}"] = {"step_count": int(episodes), **_per_episode(group)}
    final = run_file(row["run_dir"], root, INSIDE.evaluation_csv(int(row["seed"]), int(row["eval_episodes"])))
    if final is not None:
        run["absolute_metrics"] = _per_episode(pd.read_csv(final))
    else:
        run["absolute_metrics"] = {metric: [float(row[column])] for metric, column in _BOARD_COLUMNS.items()}
    return run


def marl_eval_data(boards: Sequence[pd.DataFrame], environment: str = "highway-env") -> dict[str, Any]:
    """marl-eval's raw data of boards (:func:`ind_sb3.results.board_io.read_leaderboard`'s frames), every row a run.

    A method with several rows of one seed (reruns) keeps the last one, as the rankings do.
    """
    tasks: dict[str, Any] = {}
    for board in boards:
        root = runs_root(board)
        several_roads = board.groupby("experiment")["road_hash"].nunique()
        for _, row in board.drop_duplicates(
            ["experiment", "road_hash", "algo", "rules", "seed"], keep="last"
        ).iterrows():
            task = str(row["experiment"])
            if several_roads.get(task, 1) > 1:
                task += f"@road{row['road_hash']}"
            algorithm = str(row["algo"]) + (f"+rules:{row['rules']}" if row["rules"] else "")
            runs = tasks.setdefault(task, {}).setdefault(algorithm, {})
            runs[f"run_{int(row['seed'])}"] = _run(row, root)
    return {environment: tasks}


#: The formats ``python -m ind_sb3.leaderboard BOARD --export FORMAT PATH`` writes.
EXPORT_FORMATS = ("marl-eval",)


def write_marl_eval(boards: Sequence[pd.DataFrame], out: Path) -> str:
    """Write boards as marl-eval's raw-data JSON (:func:`marl_eval_data`) to ``out``, atomically.

    :returns: The line that says what was written (tasks, algorithms, runs).
    """
    data = marl_eval_data(boards)
    atomic_write_text(out, json.dumps(data, indent=1) + "\n")
    tasks = data["highway-env"]
    runs = sum(len(r) for task in tasks.values() for r in task.values())
    return f"wrote: {out} ({len(tasks)} tasks, {sum(len(t) for t in tasks.values())} algorithms, {runs} runs)"
