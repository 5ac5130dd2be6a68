"""What the leaderboard reads from the run folders its rows point to: held-out learning curves and per-agent results.

* **Held-out learning curves** (the protocol of marl-eval and BenchMARL): each learner run's ``evaluations.csv``
  (:mod:`ind_sb3.learners.heldout`) gives, per point, the run's held-out joint score (per scene the mean over
  agents, then the mean over scenes) and crash rate; per training budget and method, the IQM over seeds with a 95%
  stratified-bootstrap band, against training episodes: ``<board>_heldout.png``.
* **Per-agent results**: each row's final evaluation, ``eval.csv`` in ``RUN_DIR/eval/seed<s>__ep<n>/``
  (:func:`ind_sb3.evaluation.runs.evaluation_dir`), gives each agent's mean score and crash rate; per ranking and
  method, the IQM over seeds per agent index (with an interval from 2 seeds on): a markdown table and
  ``<board>_agents.png``. Independent learners differ by spawn position (agent_0 spawns rearmost).

Run folders are not in git: runs without their files are skipped, and a figure is never replaced by one drawn
from fewer runs (:func:`ind_sb3.results.plots.draw_from_run_folders`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from ind_sb3.config import evaluation_seeds
from ind_sb3.results.markdown import md_escape, set_heading
from ind_sb3.results.plots import draw_from_run_folders, group_label, new_figure, save_figure
from ind_sb3.results.ranking import learner_methods, ranked_methods
from ind_sb3.results.run_files import read_run_csv, run_file, runs_root
from ind_sb3.results.run_paths import INSIDE
from ind_sb3.results.schema import BOOTSTRAP_REPS
from ind_sb3.results.stats import bootstrap_ci, iqm

_EVALUATION_COLUMNS = ["train_episodes", "episode", "agent", "score", "crashed"]
_EVAL_COLUMNS = ["episode", "agent", "score", "crashed"]


def _interval(values: np.ndarray, reps: int, seed: int) -> tuple[float, float, float]:
    """IQM over runs with its stratified-bootstrap interval (the point twice for one run)."""
    point = iqm(values)
    if values.size < 2:
        return point, point, point
    low, high = bootstrap_ci(values, iqm, reps=reps, seed=seed)
    return point, low, high


# ----------------------------------------------------------------------------------------------
# Held-out learning curves
# ----------------------------------------------------------------------------------------------


class CurveSet(NamedTuple):
    """The held-out curves of one training budget: per method, one ``evaluations.csv`` per run (seed)."""

    experiment: Any
    train_budget: str
    methods: dict[str, list[Path]]


def find_heldout_curves(
    df: pd.DataFrame, root: str | os.PathLike[str] | None = None
) -> tuple[list[CurveSet], list[str]]:
    """Find the ``evaluations.csv`` of a leaderboard's learner runs, one curve set per experiment and budget.

    :param df: Leaderboard rows.
    :param root: Where relative run dirs are looked up (see :func:`ind_sb3.results.run_files.runs_root`).
    :returns: The curve sets with a run each at least, and the learner runs without the file (``algo seed N``).
    """
    root_dir = runs_root(df, root)
    sets: dict[tuple[Any, str], CurveSet] = {}
    missing: list[str] = []
    for experiment, budget, method, group in learner_methods(df):
        files: list[Path] = []
        for run_dir, seed, algo in zip(group["run_dir"], group["seed"], group["algo"], strict=True):
            found = run_file(run_dir, root_dir, INSIDE.evaluations)
            if found is None:
                missing.append(f"{algo} seed {seed} ({budget})")
            elif found not in files:  # one run evaluated at two sizes is two rows, one curve
                files.append(found)
        if files:
            sets.setdefault((experiment, budget), CurveSet(experiment, budget, {})).methods[method] = files
    return list(sets.values()), missing


def run_heldout_curve(path: Path) -> pd.DataFrame:
    """One run's held-out curve: per point (``train_episodes``), its joint score and crash rate.

    The joint score of a scene is the mean over agents of their scores; a point's score is the mean over its
    scenes, its crash rate the share of (scene, agent) pairs that crashed.

    :param path: The run's ``evaluations.csv``.
    :returns: Columns score, crash_rate and scenes, indexed by train_episodes (ascending).
    :raises LeaderboardError: If the file is malformed.
    """
    what = "one row per scene per agent per evaluation, from --eval-every"
    rows = read_run_csv(path, _EVALUATION_COLUMNS, what, numeric=("score", "crashed"))
    per_scene = rows.groupby(["train_episodes", "episode"])[["score", "crashed"]].mean()
    points = per_scene.groupby(level="train_episodes")
    return pd.DataFrame({"score": points["score"].mean(), "crash_rate": points["crashed"].mean()}).assign(
        scenes=points.size()
    )


def heldout_curve_points(files: Sequence[Path], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> pd.DataFrame:
    """A method's curve across seeds: at every point all its runs have, the IQM over runs of the score and the
    crash rate, each with a stratified-bootstrap interval over runs.

    :param files: The method's runs' ``evaluations.csv``.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed.
    :returns: Columns train_episodes, n_runs, scenes, and score, score_low, score_high, crash_rate, crash_rate_low,
        crash_rate_high; one row per common point.
    """
    curves = [run_heldout_curve(path) for path in files]
    common = sorted(set.intersection(*(set(curve.index) for curve in curves)))
    rows = []
    for point in common:
        row: dict[str, Any] = {"train_episodes": point, "n_runs": len(curves)}
        row["scenes"] = int(min(curve.loc[point, "scenes"] for curve in curves))
        for metric in ("score", "crash_rate"):
            values = np.array([curve.loc[point, metric] for curve in curves], dtype=np.float64)
            row[metric], row[f"{metric}_low"], row[f"{metric}_high"] = _interval(values, reps, seed)
        rows.append(row)
    return pd.DataFrame(rows)


def plot_heldout_curves(
    curve_sets: Sequence[CurveSet], path: str | os.PathLike[str], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> Path:
    """Draw the held-out curves: per curve set (training budget) a row of two panels, score and crash rate.

    :param curve_sets: From :func:`find_heldout_curves`.
    :param path: PNG file to write.
    :param reps: Bootstrap replicates of the bands.
    :param seed: Bootstrap seed.
    :returns: The written path.
    """
    several = len({curve_set.experiment for curve_set in curve_sets}) > 1
    fig = new_figure(12.0, 0.6 + 4.0 * len(curve_sets))
    axes = np.atleast_2d(fig.subplots(len(curve_sets), 2, squeeze=False))
    scenes: set[int] = set()
    for (ax_score, ax_crash), curve_set in zip(axes, curve_sets, strict=True):
        for i, (method, files) in enumerate(curve_set.methods.items()):
            points = heldout_curve_points(files, reps, seed)
            if points.empty:
                continue
            scenes.update(points["scenes"])
            n_runs = int(points["n_runs"].iloc[0])
            label = f"{group_label(curve_set.experiment, method, several)} (n={n_runs} seed{'s' * (n_runs > 1)})"
            for ax, metric in ((ax_score, "score"), (ax_crash, "crash_rate")):
                x = points["train_episodes"].to_numpy()
                ax.plot(x, points[metric], color=f"C{i % 10}", marker="o", markersize=3, linewidth=1.8, label=label)
                if n_runs > 1:
                    low, high = points[f"{metric}_low"], points[f"{metric}_high"]
                    ax.fill_between(x, low, high, color=f"C{i % 10}", alpha=0.2, linewidth=0)
        where = f"{curve_set.experiment}, " if several else ""
        ax_score.set_title(f"{where}training budget {curve_set.train_budget}: held-out joint score")
        ax_crash.set_title(f"{where}training budget {curve_set.train_budget}: held-out crash rate")
        ax_score.set_ylabel("joint score, IQM over seeds")
        ax_crash.set_ylabel("share of agents crashed, IQM over seeds")
        ax_crash.set_ylim(-0.02, 1.02)
        for ax in (ax_score, ax_crash):
            ax.set_xlabel("training episodes (shared)")
            ax.grid(alpha=0.3)
        ax_score.legend(loc="best", fontsize="small")
    per_point = "" if not scenes else f"{min(scenes)}" if len(scenes) == 1 else f"{min(scenes)}-{max(scenes)}"
    fig.suptitle(
        f"Held-out learning curves ({per_point} fixed held-out scenes per point): IQM over seeds, "
        "shaded 95% stratified-bootstrap interval"
    )
    return save_figure(fig, path)


def draw_heldout_curves(df: pd.DataFrame, path: Path, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> str | None:
    """Draw ``<board>_heldout.png`` from the runs that have an ``evaluations.csv`` (see
    :func:`ind_sb3.results.plots.draw_from_run_folders` for when it is not drawn).

    :returns: A line for stdout naming the figure, or ``None`` if nothing was written.
    """
    curve_sets, missing = find_heldout_curves(df)
    n_found = sum(len(files) for curve_set in curve_sets for files in curve_set.methods.values())
    return draw_from_run_folders(
        "held-out learning curves",
        path,
        n_found,
        missing,
        lambda: plot_heldout_curves(curve_sets, path, reps, seed),
        absent="evaluations.csv",
        looked_for="evaluations.csv (written by --eval-every)",
    )


# ----------------------------------------------------------------------------------------------
# Per-agent results
# ----------------------------------------------------------------------------------------------


def _final_evaluation(row: pd.Series, root: Path | None) -> Path | None:
    """The ``eval.csv`` of a row's final evaluation: ``RUN_DIR/eval/seed<s>__ep<n>/eval.csv``, or an older run
    folder's own ``eval.csv`` when its scenes are the row's (runs before evaluation folders existed)."""
    seed, episodes = int(row["seed"]), int(row["eval_episodes"])
    found = run_file(row["run_dir"], root, INSIDE.evaluation_csv(seed, episodes))
    if found is not None:
        return found
    older = run_file(row["run_dir"], root, "eval.csv")
    if older is not None:
        scenes = pd.read_csv(older, usecols=["seed"])["seed"]
        if set(scenes) == set(evaluation_seeds(seed, episodes)):
            return older
    return None


def run_agent_results(path: Path) -> pd.DataFrame:
    """One run's final evaluation per agent: mean score and crash rate over its episodes.

    :param path: The run's ``eval.csv``.
    :returns: Columns score, crash_rate, indexed by agent (agent_0 first).
    """
    what = "one row per episode per agent, from the final evaluation"
    rows = read_run_csv(path, _EVAL_COLUMNS, what, numeric=("score", "crashed"))
    per_agent = rows.groupby("agent")[["score", "crashed"]].mean().rename(columns={"crashed": "crash_rate"})
    return per_agent.sort_index(key=lambda names: names.map(_agent_index))


def _agent_index(agent: str) -> int:
    tail = str(agent).rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else 0


class AgentResults(NamedTuple):
    """Per-agent results of the methods of the rankings, and the runs without a final ``eval.csv``."""

    table: pd.DataFrame
    """Columns experiment, train_budget, eval_episodes, method, agent, n_seeds, score, score_low, score_high,
    crash_rate, crash_rate_low, crash_rate_high."""
    n_found: int
    missing: list[str]


def agent_results(
    df: pd.DataFrame, reps: int = BOOTSTRAP_REPS, seed: int = 0, root: str | os.PathLike[str] | None = None
) -> AgentResults:
    """Per ranking (as :func:`ind_sb3.results.ranking.summarize`'s, by score) and method: per agent index the IQM
    over seeds of each run's mean score and crash rate in its final evaluation, with stratified-bootstrap
    intervals from 2 seeds on (the point itself with one).

    :param df: Leaderboard rows.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed.
    :param root: Where relative run dirs are looked up.
    """
    root_dir = runs_root(df, root)
    rows: list[dict[str, Any]] = []
    missing: list[str] = []
    n_found = 0
    seen: set[tuple[str, int]] = set()  # a baseline's run is in every ranking of its evaluation size: count it once
    for method in ranked_methods(df, "score"):
        per_run = []
        for _, row in method.runs.iterrows():
            path = _final_evaluation(row, root_dir)
            key = (str(row["run_dir"]), int(row["seed"]))
            if path is None:
                if key not in seen:
                    budget = f" ({method.train_budget})" if method.trained else ""
                    missing.append(f"{row['algo']} seed {row['seed']}{budget}")
            else:
                n_found += key not in seen
                per_run.append(run_agent_results(path))
            seen.add(key)
        if not per_run:
            continue
        agents = sorted(set.intersection(*(set(r.index) for r in per_run)), key=_agent_index)
        for agent in agents:
            result: dict[str, Any] = {
                "experiment": method.experiment,
                "train_budget": method.train_budget,
                "eval_episodes": method.eval_episodes,
                "method": method.label,
                "agent": agent,
                "n_seeds": len(per_run),
            }
            for metric in ("score", "crash_rate"):
                values = np.array([r.loc[agent, metric] for r in per_run], dtype=np.float64)
                result[metric], result[f"{metric}_low"], result[f"{metric}_high"] = _interval(values, reps, seed)
            rows.append(result)
    return AgentResults(pd.DataFrame(rows), n_found, missing)


def _sets(table: pd.DataFrame) -> list[tuple[tuple[Any, str, Any], pd.DataFrame]]:
    """The table's rankings in order: ((experiment, train_budget, eval_episodes), rows)."""
    keys = list(zip(table["experiment"], table["train_budget"], table["eval_episodes"], strict=True))
    return [(key, table[[k == key for k in keys]]) for key in dict.fromkeys(keys)]


def agents_markdown(table: pd.DataFrame) -> str:
    """Render :func:`agent_results`'s table as markdown, one line per method and agent, under a bold line per
    ranking when there are several.

    :param table: ``agent_results(...).table``.
    :returns: The tables.
    """
    blocks = []
    sets = _sets(table)
    with_experiment = len({key[0] for key, _ in sets}) > 1

    def cell(r: Any, metric: str, spec: str) -> str:
        point, low, high = getattr(r, metric), getattr(r, f"{metric}_low"), getattr(r, f"{metric}_high")
        return f"{point:{spec}}" if r.n_seeds < 2 else f"{point:{spec}} [{low:{spec}}, {high:{spec}}]"

    for (experiment, budget, eval_episodes), rows in sets:
        lines = [
            "| algo | agent | seeds | IQM score [95% CI] | IQM crash_rate [95% CI] |",
            "| :--- | :--- | ---: | ---: | ---: |",
        ]
        if len(sets) > 1:
            evals = None if pd.isna(eval_episodes) else int(eval_episodes)
            name = (f"{experiment}, " if with_experiment else "") + set_heading(budget, evals)
            lines = [f"**{md_escape(name)}**", "", *lines]
        for r in rows.itertuples(index=False):
            cells = [md_escape(r.method), md_escape(r.agent), str(r.n_seeds)]
            lines.append("| " + " | ".join([*cells, cell(r, "score", ".1f"), cell(r, "crash_rate", ".3f")]) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def plot_agent_results(table: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Draw score and crash rate per agent index, per method (IQM over seeds, error bars: the intervals), a row of
    two panels per ranking.

    :param table: ``agent_results(...).table``, not empty.
    :param path: PNG file to write.
    :returns: The written path.
    """
    sets = _sets(table)
    with_experiment = len({key[0] for key, _ in sets}) > 1
    fig = new_figure(12.0, 0.6 + 4.0 * len(sets))
    axes = np.atleast_2d(fig.subplots(len(sets), 2, squeeze=False))
    for (ax_score, ax_crash), ((experiment, budget, eval_episodes), rows) in zip(axes, sets, strict=True):
        methods = list(dict.fromkeys(rows["method"]))
        width = 0.5 / max(len(methods), 1)  # methods side by side around each agent's index
        for i, method in enumerate(methods):
            mine = rows[rows["method"] == method]
            x = np.array([_agent_index(a) for a in mine["agent"]]) + (i - (len(methods) - 1) / 2) * width
            n_seeds = int(mine["n_seeds"].iloc[0])
            for ax, metric in ((ax_score, "score"), (ax_crash, "crash_rate")):
                point = mine[metric].to_numpy(dtype=np.float64)
                errors = [point - mine[f"{metric}_low"].to_numpy(), mine[f"{metric}_high"].to_numpy() - point]
                ax.errorbar(
                    x, point, yerr=errors, fmt="o", color=f"C{i % 10}", capsize=3, label=f"{method} (n={n_seeds})"
                )
        agents = sorted(set(rows["agent"]), key=_agent_index)
        evals = None if pd.isna(eval_episodes) else int(eval_episodes)
        where = (f"{experiment}, " if with_experiment else "") + set_heading(budget, evals)
        ax_score.set_title(f"{where}: score per agent", fontsize="medium")
        ax_crash.set_title("crash rate per agent", fontsize="medium")
        ax_score.set_ylabel("agent's score, IQM over seeds")
        ax_crash.set_ylabel("agent's crash rate, IQM over seeds")
        ax_crash.set_ylim(-0.02, 1.02)
        for ax in (ax_score, ax_crash):
            ax.set_xticks([_agent_index(a) for a in agents], [str(a) for a in agents])
            ax.set_xlabel("agent (agent_0 spawns rearmost)")
            ax.grid(alpha=0.3)
        ax_score.legend(loc="best", fontsize="small")
    fig.suptitle("Final evaluation per agent: IQM over seeds, error bars 95% stratified-bootstrap intervals")
    return save_figure(fig, path)


def draw_agent_results(results: AgentResults, path: Path) -> str | None:
    """Draw ``<board>_agents.png`` and write its table, ``<board>_agents.csv`` (see
    :func:`ind_sb3.results.plots.draw_from_run_folders` for when they are not).

    :returns: A line for stdout naming the figure, or ``None`` if nothing was written.
    """

    def draw() -> None:
        plot_agent_results(results.table, path)
        # The table's data beside the figure, for the README (ind_sb3.results.readme): run folders are not in git.
        results.table.to_csv(path.with_suffix(".csv"), index=False)

    return draw_from_run_folders(
        "per-agent figure" if results.n_found else "per-agent table and figure",
        path,
        results.n_found,
        results.missing,
        draw,
        runs="runs",
        absent="final evaluation (eval.csv)",
        looked_for="final evaluation (RUN_DIR/eval/seed<s>__ep<n>/eval.csv)",
    )
