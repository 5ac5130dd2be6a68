"""A leaderboard's figures: the interval plot of a ranking, and the training curves of its learners across seeds.

Figures are drawn on a Figure with an explicit Agg canvas instead of pyplot: no global backend switch or pyplot
state, so plotting here neither disturbs an interactive session nor races with threads. A figure made from run
folders (which are not in git) is never replaced by one drawn from fewer runs (:func:`draw_from_run_folders`).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd

from ind_sb3.results.ranking import learner_methods, method_labels, set_keys
from ind_sb3.results.run_files import read_run_csv, run_file, runs_root
from ind_sb3.results.schema import LOWER_IS_BETTER, NO_TRAINING, UNITS, LeaderboardError

# matplotlib is imported where it is used: training processes and the CLI's error path should not pay for it.
if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "draw_from_run_folders",
    "draw_learning_curves",
    "find_learning_curves",
    "group_label",
    "intervals_filename",
    "new_figure",
    "plot_intervals",
    "plot_learning_curves",
    "save_figure",
]


_EPISODE_COLUMNS: Final[list[str]] = ["episode", "agent", "score"]


def new_figure(width: float, height: float) -> Figure:
    """Make a figure with an Agg canvas attached.

    :param width: Inches.
    :param height: Inches.
    :returns: The figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG, creating parent directories.

    :param fig: Figure.
    :param path: Output file.
    :returns: The output path.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png", dpi=120)
    return out


def group_label(experiment: Any, algo: Any, several_experiments: bool) -> str:
    """Label of one (experiment, algo) group.

    :param experiment: Experiment name.
    :param algo: Algorithm name.
    :param several_experiments: Whether the experiment must be shown to tell groups apart.
    :returns: The label.
    """
    return f"{experiment} / {algo}" if several_experiments else str(algo)


def plot_intervals(summary_df: pd.DataFrame, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Draw an rliable-style interval plot: per group, the IQM and mean with their CIs.

    Two panels share the y axis (IQM left, mean right). Each group is one row, best first: the
    shaded bar spans the confidence interval and the dark tick marks the point estimate (a run
    group with one seed shows only the tick). A summary of several training budgets or evaluation
    sizes shows its rankings one below the other, each under a bold line naming its set.

    :param summary_df: Output of :func:`~ind_sb3.results.ranking.summarize`.
    :param path: PNG file to write.
    :param title: Figure title; a default naming the metric and interval is used if ``None``.
    :returns: The written path.
    :raises LeaderboardError: If ``summary_df`` has no rows.
    """
    if summary_df.empty:
        raise LeaderboardError("nothing to plot: the summary has no rows; expected at least one run")
    metric = str(summary_df.attrs.get("metric", "score"))
    pct = f"{100 * summary_df.attrs.get('confidence', 0.95):g}%"
    higher = bool(summary_df.attrs.get("higher_is_better", metric not in LOWER_IS_BETTER))
    several = summary_df["experiment"].nunique() > 1
    keys = set_keys(summary_df)
    several_sets = len(set(keys)) > 1
    # Top to bottom: per set, a heading line (with several sets) and then its ranked rows.
    slots: list[tuple[str, int | None]] = []
    for row, (set_key, method, r) in enumerate(
        zip(keys, method_labels(summary_df), summary_df.itertuples(index=False), strict=True)
    ):
        if several_sets and (row == 0 or keys[row - 1] != set_key):
            budget, evals = set_key
            trained = "no training" if budget == NO_TRAINING else f"trained {budget}"
            slots.append((trained + ("" if evals is None else f", eval {evals} episodes"), None))
        slots.append((f"{group_label(r.experiment, method, several)}  (n={r.n_seeds})", row))
    n = len(slots)
    fig = new_figure(11.0, 1.6 + 0.55 * n)
    axes = fig.subplots(1, 2, sharey=True)
    ys = np.arange(n)[::-1]  # first (best) row at the top
    panels = [("IQM", "iqm"), ("Mean", "mean")]
    for ax, (name, key) in zip(axes, panels, strict=True):
        for y, (_, slot_row) in zip(ys, slots, strict=True):
            if slot_row is None:  # a set's heading: a rule above it, except at the top
                if y < n - 1:
                    ax.axhline(y + 0.5, color="grey", linewidth=0.6, alpha=0.6)
                continue
            r = summary_df.iloc[slot_row]
            color = f"C{slot_row % 10}"
            low, high, point = r[f"{key}_ci_low"], r[f"{key}_ci_high"], r[key]
            ax.barh(y, high - low, left=low, height=0.6, color=color, alpha=0.35, edgecolor=color)
            ax.plot([point, point], [y - 0.3, y + 0.3], color=color, linewidth=3)
            ax.plot([point, point], [y - 0.3, y + 0.3], color="black", linewidth=0.8)
        # Bars pin the autoscaled limits to their edges (sticky edges), so pad the range by hand.
        lo = float(np.nanmin(summary_df[f"{key}_ci_low"].to_numpy(dtype=np.float64)))
        hi = float(np.nanmax(summary_df[f"{key}_ci_high"].to_numpy(dtype=np.float64)))
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 1e-3)
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_title(f"{name} ({pct} CI)")
        ax.set_xlabel(f"{metric} [{UNITS.get(metric, 'value')}]")
        ax.grid(axis="x", alpha=0.3)
        ax.set_axisbelow(True)
    axes[0].set_yticks(ys, [label for label, _ in slots])
    for tick, (_, slot_row) in zip(axes[0].get_yticklabels(), slots, strict=True):
        if slot_row is None:
            tick.set_fontweight("bold")
    axes[0].set_ylim(-0.7, n - 0.3)
    direction = "higher is better" if higher else "lower is better"
    default = f"{metric} over seeds: IQM and mean, {pct} stratified-bootstrap CIs ({direction})"
    fig.suptitle(title if title is not None else default)
    return save_figure(fig, path)


def intervals_filename(stem: str, metric: str) -> str:
    """The interval plot's file name for a metric: ``<stem>_intervals.png`` for the score, else
    ``<stem>_intervals_<metric>.png``, so that plots of different metrics never replace each other.

    :param stem: The leaderboard file's stem.
    :param metric: The ranked metric.
    :returns: The file name.
    """
    return f"{stem}_intervals.png" if metric == "score" else f"{stem}_intervals_{metric}.png"


def _joint_curve(episodes_csv: Path, window: int) -> np.ndarray:
    """Per-episode joint score (mean over agents) of one run, smoothed by a trailing moving average.

    :param episodes_csv: One row per episode per agent with columns episode, agent, score, ...
    :param window: Moving-average width in episodes; the first ``window - 1`` points average fewer.
    :returns: Smoothed joint score per episode, in episode order.
    :raises LeaderboardError: If the file can't be read or lacks the needed columns.
    """
    episodes = read_run_csv(episodes_csv, _EPISODE_COLUMNS, "one row per episode per agent")
    joint = episodes["score"].groupby(episodes["episode"], sort=True).mean()
    return joint.rolling(window, min_periods=1).mean().to_numpy(dtype=np.float64)


def find_learning_curves(
    df: pd.DataFrame, root: str | os.PathLike[str] | None = None
) -> tuple[dict[str, list[Path]], list[str]]:
    """Find the training episodes of the learner runs of a leaderboard (the last row of each cell).

    Learners are grouped per (experiment, algo, config hash, training budget): curves of different
    budgets are different groups. Baselines (``train_budget`` ``none``) have no training and are skipped.

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :param root: Where relative run dirs are looked up if not found as given; defaults to the
        parent of the directory of ``df.attrs["source"]`` (the project root), if known.
    :returns: The episodes.csv files per group label, and the learner runs without one (as
        ``algo seed N`` texts, e.g. because run folders are not in git).
    """
    root_dir = runs_root(df, root)
    methods = learner_methods(df)
    several = len({experiment for experiment, *_ in methods}) > 1
    several_budgets = len({budget for _, budget, *_ in methods}) > 1
    found: dict[str, list[Path]] = {}
    missing: list[str] = []
    for experiment, budget, method, group in methods:
        label = group_label(experiment, method, several) + (f" @ {budget}" if several_budgets else "")
        for run_dir, seed, algo in zip(group["run_dir"], group["seed"], group["algo"], strict=True):
            episodes = run_file(run_dir, root_dir)
            if episodes is None:
                missing.append(f"{algo} seed {seed}" + (f" ({budget})" if several_budgets else ""))
            else:
                found.setdefault(label, []).append(episodes)
    return found, missing


def plot_learning_curves(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    window: int = 20,
    *,
    root: str | os.PathLike[str] | None = None,
) -> list[str]:
    """Plot training curves: per group, the mean over seeds of the smoothed joint score, with a band.

    For every learner run (see :func:`find_learning_curves`) whose ``run_dir`` holds an ``episodes.csv``,
    the joint score of each training episode (mean over agents) is smoothed with a trailing moving
    average of ``window`` episodes. The runs of a group are cut to the shortest one, so every point
    averages the same seeds, and shown as their mean with a shaded 95 % interval of mean ± 1.96
    standard errors over seeds (no band for a single seed). Runs without an episodes.csv are skipped.
    If no run has one, nothing is written (an existing plot at ``path`` stays as it is).

    :param df: Leaderboard rows, e.g. from :func:`~ind_sb3.results.board_io.read_leaderboard`.
    :param path: PNG file to write.
    :param window: Moving-average width in episodes (>= 1).
    :param root: Where relative run dirs are looked up if not found as given; defaults to the
        parent of the directory of ``df.attrs["source"]`` (the project root), if known.
    :returns: Labels of the groups that got a curve, in plotting order; empty if nothing was written.
    :raises ValueError: If ``window < 1``.
    :raises LeaderboardError: If an existing episodes.csv is malformed.
    """
    if window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    curves: dict[str, list[np.ndarray]] = {}
    for label, files in find_learning_curves(df, root)[0].items():
        for episodes in files:
            curve = _joint_curve(episodes, window)
            if curve.size:
                curves.setdefault(label, []).append(curve)
    if not curves:
        return []

    from matplotlib.patches import Patch

    fig = new_figure(10.0, 6.0)
    ax = fig.subplots()
    handles: list[Any] = []
    for i, (label, group_curves) in enumerate(curves.items()):
        horizon = min(c.size for c in group_curves)
        matrix = np.stack([c[:horizon] for c in group_curves])
        x = np.arange(1, horizon + 1)
        center = matrix.mean(axis=0)
        n = matrix.shape[0]
        color = f"C{i % 10}"
        (line,) = ax.plot(x, center, color=color, linewidth=1.8, label=f"{label} (n={n} seed{'s' if n > 1 else ''})")
        handles.append(line)
        if n > 1:
            half = 1.96 * matrix.std(axis=0, ddof=1) / math.sqrt(n)
            ax.fill_between(x, center - half, center + half, color=color, alpha=0.2, linewidth=0)
    handles.append(Patch(color="grey", alpha=0.3, label="shaded: 95% CI, mean ± 1.96 SEM over seeds"))
    ax.legend(handles=handles, loc="best", fontsize="small")
    ax.set_xlabel("training episode")
    ax.set_ylabel("joint score (mean over agents of episode return)")
    ax.set_title(f"Learning curves: joint training score, moving average over {window} episodes")
    ax.grid(alpha=0.3)
    save_figure(fig, path)
    return list(curves)


def draw_from_run_folders(
    what: str,
    path: Path,
    n_found: int,
    missing: Sequence[str],
    draw: Callable[[], object],
    *,
    runs: str = "learner runs",
    absent: str = "run folder",
    looked_for: str = "run folder (episodes.csv)",
) -> str | None:
    """Draw a figure made from run folders unless that would replace a plot of more runs; say why on stderr if not.

    Nothing is drawn when no run has its files here (run folders are not in git), and an existing figure is left
    as it is when some are missing (it may have been drawn from all of them; ``--out DIR`` draws the ones found).

    :param what: The figure, for messages (e.g. ``learning curves``).
    :param path: The figure's file.
    :param n_found: Runs whose files were found.
    :param missing: The runs without them, as short texts (``algo seed N``).
    :param draw: Draws the figure into ``path``.
    :param runs: What the runs are, for messages.
    :param absent: What a missing run lacks, for messages.
    :param looked_for: What was looked for, for the message when nothing was found.
    :returns: A line for stdout naming the written figure, or ``None`` if nothing was written.
    """
    if not n_found:
        reason = (
            f"none of the {len(missing)} {runs} has its {looked_for} here (run folders are not in git)"
            if missing
            else f"the board has no {runs}"
        )
        kept = f"; {path} left as it is" if path.exists() else ""
        print(f"{what} not drawn: {reason}{kept}", file=sys.stderr)
        return None
    if missing and path.exists():
        print(
            f"{what} not drawn: {len(missing)} of {len(missing) + n_found} {runs} have no {absent} "
            f"here ({', '.join(missing[:4])}{', ...' if len(missing) > 4 else ''}), so {path} (perhaps drawn from "
            f"all of them) is left as it is; give --out DIR to draw the {n_found} found",
            file=sys.stderr,
        )
        return None
    draw()
    if missing:
        print(f"{what} without {len(missing)} runs that have no {absent} here", file=sys.stderr)
    return f"{what}: {path}"


def draw_learning_curves(df: pd.DataFrame, path: Path, window: int) -> str | None:
    """Draw the learning curves unless that would replace a plot of more runs (see :func:`draw_from_run_folders`).

    :param df: Leaderboard rows.
    :param path: The curve plot.
    :param window: Moving-average width.
    :returns: A line for stdout naming the written plot, or ``None`` if nothing was written.
    """
    found, missing = find_learning_curves(df)
    n_found = sum(len(files) for files in found.values())
    return draw_from_run_folders(
        "learning curves", path, n_found, missing, lambda: plot_learning_curves(df, path, window=window)
    )
