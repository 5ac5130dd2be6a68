"""CSV leaderboards of runs: concurrent-safe appends, validated reads, summaries, plots and a CLI.

A leaderboard CSV has one row per (algorithm, seed) run with the columns of
:data:`LEADERBOARD_COLUMNS`. Many training processes append to the same file at once;
:func:`append_row` serializes them with a lock file and replaces the file atomically, so readers
never see a torn row. :func:`summarize` aggregates the runs of each (experiment, algo) the rliable
way (IQM and mean with stratified-bootstrap intervals, see :mod:`ind_sb3.stats`).

Command line::

    python -m ind_sb3.leaderboard leaderboards/highway.csv [--metric score] [--out DIR] [--reps N] [--seed S]

prints the ranked markdown table and writes ``<stem>_intervals.png`` and ``<stem>_curves.png`` next
to the CSV (or into ``--out``).

Relative ``run_dir`` values are looked up as given (relative to the working directory) and, if no
``episodes.csv`` is there, relative to the leaderboard file's parent's parent, which is the project
root for the usual ``<root>/leaderboards/<name>.csv`` layout.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
import tempfile
from collections.abc import Mapping, Sequence
from contextlib import suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd
from filelock import FileLock

from ind_sb3.cli import ArgumentParser
from ind_sb3.metrics import METRICS

# matplotlib and ind_sb3.stats (scipy) are imported where they are used: training processes import
# this module only to append a row, and the CLI should report bad input without paying ~1.5 s of
# imports first.
if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "LEADERBOARD_COLUMNS",
    "LOWER_IS_BETTER",
    "METRIC_COLUMNS",
    "NUMERIC_COLUMNS",
    "LeaderboardError",
    "append_row",
    "main",
    "plot_intervals",
    "plot_learning_curves",
    "read_leaderboard",
    "summarize",
    "to_markdown",
]

# A list rather than a tuple: ``df[LEADERBOARD_COLUMNS]`` with a tuple would be read by pandas as
# one (MultiIndex) key.
LEADERBOARD_COLUMNS: Final[list[str]] = [
    "experiment",  # experiment (config) name the run belongs to; summaries are made per experiment
    "algo",  # learner or baseline name: dqn, ppo, random, idle, slower, idm, ...
    "seed",  # integer seed of the run (training and evaluation)
    "train_episodes",  # episodes played during training (0 for baselines)
    "train_timesteps",  # environment steps taken during training (0 for baselines)
    "eval_episodes",  # number of evaluation episodes the metrics below average over
    "score",  # joint eval score: mean over episodes of the mean over agents of each agent's summed reward
    "score_std",  # std over evaluation episodes of the per-episode joint score
    "avg_reward",  # mean per-step reward, over eval episodes and agents
    "length",  # mean eval episode length in steps
    "crash_rate",  # fraction of eval (episode, agent) pairs that ended in a crash
    "spawn_crash_rate",  # fraction crashed right at spawn, which no policy could avoid
    "mean_speed",  # mean speed in m/s, over eval episodes and agents
    "distance",  # mean distance driven per episode in m, over eval episodes and agents
    "right_lane_share",  # mean fraction of eval steps spent in the rightmost lane
    "wall_time_s",  # wall-clock seconds of the whole run (training + evaluation)
    "steps_per_s",  # training environment steps per wall-clock second
    "versions",  # versions of the key packages, e.g. "stable-baselines3=2.7.0;highway-env=1.12.0"
    "git_commit",  # commit of this repository the run was made from
    "config_hash",  # hash of the resolved run config, to tell apart same-named runs with other settings
    "run_dir",  # run output directory (holds episodes.csv); relative paths are from the project root
    "finished_at",  # ISO-8601 UTC timestamp of when the run finished
]

#: Columns that :func:`summarize` can aggregate and the CLI accepts as ``--metric``.
METRIC_COLUMNS: Final[list[str]] = [METRICS[0], "score_std", *METRICS[1:], "wall_time_s", "steps_per_s"]

#: Columns that must hold numbers (an empty cell is read as missing).
NUMERIC_COLUMNS: Final[list[str]] = [
    "seed",
    "train_episodes",
    "train_timesteps",
    "eval_episodes",
    *METRIC_COLUMNS,
]

#: Metrics where smaller is better; rankings put the smallest first for these.
LOWER_IS_BETTER: Final[frozenset[str]] = frozenset({"crash_rate", "spawn_crash_rate", "wall_time_s"})

_UNITS: Final[dict[str, str]] = {
    "score": "joint return per episode",
    "score_std": "joint return per episode",
    "avg_reward": "reward per step",
    "length": "steps",
    "crash_rate": "fraction of episodes",
    "spawn_crash_rate": "fraction of episodes",
    "mean_speed": "m/s",
    "distance": "m",
    "right_lane_share": "fraction of steps",
    "wall_time_s": "s",
    "steps_per_s": "steps/s",
}

_EPISODE_COLUMNS: Final[list[str]] = ["episode", "agent", "score"]

#: How long :func:`append_row` waits for another writer before giving up.
DEFAULT_LOCK_TIMEOUT_S: Final[float] = 120.0

_SUMMARY_COLUMNS: Final[list[str]] = [
    "experiment",
    "rank",
    "algo",
    "n_seeds",
    "mean",
    "mean_ci_low",
    "mean_ci_high",
    "iqm",
    "iqm_ci_low",
    "iqm_ci_high",
    "std",
]


class LeaderboardError(ValueError):
    """A leaderboard (or a run's episodes.csv) is missing or malformed; the message says how."""


# ----------------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------------


def _check_keys(row: Mapping[str, Any]) -> None:
    """Raise unless ``row`` has exactly the keys of :data:`LEADERBOARD_COLUMNS`.

    :param row: Candidate row.
    :raises ValueError: Naming the unknown and missing keys and listing the accepted ones.
    """
    unknown = sorted(str(k) for k in row if k not in LEADERBOARD_COLUMNS)
    missing = [c for c in LEADERBOARD_COLUMNS if c not in row]
    if unknown or missing:
        parts = []
        if unknown:
            parts.append(f"unknown keys {unknown}")
        if missing:
            parts.append(f"missing keys {missing}")
        raise ValueError(
            f"leaderboard row has {' and '.join(parts)}; accepted keys (all required): {', '.join(LEADERBOARD_COLUMNS)}"
        )


def _cell(value: Any) -> str:
    """Render one value as CSV cell text.

    :param value: Cell value; ``None`` becomes an empty cell.
    :returns: The text.
    """
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        # repr is the shortest text that parses back to the same float, so nothing is rounded away.
        return repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def _csv_line(values: Sequence[Any]) -> bytes:
    """Encode one CSV record, quoted as needed, ending in ``\\n``.

    :param values: Cell values in column order.
    :returns: UTF-8 bytes.
    """
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(v) for v in values])
    return buf.getvalue().encode("utf-8")


def _fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable; best effort where directories can't be opened.

    :param directory: Directory whose entry changed.
    """
    with suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _atomic_write(target: Path, data: bytes) -> None:
    """Replace ``target`` with ``data`` so that readers see either the old or the new file, whole.

    :param target: File to replace.
    :param data: Full new content.
    """
    mode = (target.stat().st_mode & 0o777) if target.exists() else 0o644
    # The temp file must be in the same directory: os.replace is only atomic within one filesystem.
    # A writer killed before the replace leaves a stray ``.<name>.*.tmp`` here and the target intact.
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp_name, mode)  # mkstemp makes 0600 files; keep the leaderboard readable by others
        os.replace(tmp_name, target)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise
    _fsync_dir(target.parent)


def append_row(
    path: str | os.PathLike[str], row: Mapping[str, Any], *, timeout: float = DEFAULT_LOCK_TIMEOUT_S
) -> None:
    """Append one run to a leaderboard CSV; safe for many processes and threads at once.

    Under a :class:`filelock.FileLock` on ``path + ".lock"`` the whole new content (existing rows plus
    this one, with the header first if the file is new or empty) is written to a temp file in the
    same directory, fsynced and moved over ``path`` with :func:`os.replace`. A writer killed at any
    point therefore leaves either the old or the new file, never a torn row, and the OS drops its
    lock. Each append rewrites the file, which is fine for leaderboards of thousands of rows.

    :param path: Leaderboard CSV; missing parent directories are created.
    :param row: Exactly one value per :data:`LEADERBOARD_COLUMNS` key; ``None`` writes an empty cell.
    :param timeout: Seconds to wait for the lock held by another writer.
    :raises ValueError: If ``row`` has unknown or missing keys, or ``path`` exists with another header.
    :raises filelock.Timeout: If the lock is not acquired within ``timeout`` (a ``TimeoutError``).
    """
    _check_keys(row)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    record = _csv_line([row[c] for c in LEADERBOARD_COLUMNS])
    with FileLock(str(target) + ".lock", timeout=timeout):
        existing = target.read_bytes() if target.exists() else b""
        if existing.strip():
            first_line = existing.split(b"\n", 1)[0].decode("utf-8", errors="replace")
            header = next(csv.reader([first_line]), [])
            if header != LEADERBOARD_COLUMNS:
                # Appending under a different header would silently shift every value into the wrong column.
                raise ValueError(
                    f"{target}: existing header {header} differs from LEADERBOARD_COLUMNS; "
                    f"expected: {', '.join(LEADERBOARD_COLUMNS)}"
                )
            if not existing.endswith(b"\n"):
                existing += b"\n"
            content = existing + record
        else:
            content = _csv_line(LEADERBOARD_COLUMNS) + record
        _atomic_write(target, content)


# ----------------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------------


def read_leaderboard(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read and validate a leaderboard CSV.

    Every column of :data:`LEADERBOARD_COLUMNS` must be present (extra columns are kept), every row
    must have one field per header column, :data:`NUMERIC_COLUMNS` must hold numbers or be empty
    (read as NaN), ``seed`` must be an integer and ``algo`` non-empty. Text columns stay strings
    (empty cells are ``""``). The resolved file path is stored in ``df.attrs["source"]`` so that
    :func:`plot_learning_curves` can find relative run directories.

    :param path: Leaderboard CSV.
    :returns: One row per run, in file order.
    :raises LeaderboardError: With one line saying what is wrong and what is expected.
    """
    p = Path(path)
    expected = f"expected a leaderboard CSV with header: {','.join(LEADERBOARD_COLUMNS)}"
    if not p.exists():
        raise LeaderboardError(f"{p}: no such file; {expected}")
    if not p.is_file():
        raise LeaderboardError(f"{p}: not a regular file; {expected}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise LeaderboardError(f"{p}: not a text CSV (invalid UTF-8 at byte {exc.start}); {expected}") from None
    if not text.strip():
        raise LeaderboardError(f"{p}: file is empty; {expected}")

    reader = csv.reader(io.StringIO(text, newline=""))
    records: list[list[str]] = []
    line_numbers: list[int] = []
    try:
        header = next(reader)
        for record in reader:
            if record:  # blank lines carry no run
                records.append(record)
                line_numbers.append(reader.line_num)
    except csv.Error as exc:
        raise LeaderboardError(f"{p}: not a valid CSV near line {reader.line_num} ({exc}); {expected}") from None

    missing = [c for c in LEADERBOARD_COLUMNS if c not in header]
    if missing:
        raise LeaderboardError(f"{p}: missing required columns {', '.join(missing)}; {expected}")
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        raise LeaderboardError(f"{p}: duplicated columns {', '.join(duplicated)}; {expected}")
    for record, line in zip(records, line_numbers, strict=True):
        if len(record) != len(header):
            raise LeaderboardError(
                f"{p}: line {line} has {len(record)} fields but the header has {len(header)}; "
                "expected one field per column (the row is torn or hand-edited)"
            )

    df = pd.DataFrame(records, columns=header, dtype=str) if records else pd.DataFrame(columns=header, dtype=str)
    for col in NUMERIC_COLUMNS:
        text_values = df[col].str.strip()
        empty = text_values == ""
        numbers = pd.to_numeric(text_values.mask(empty), errors="coerce")
        bad = ~empty & numbers.isna() & (text_values.str.lower() != "nan")
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise LeaderboardError(
                f"{p}: column {col} has non-numeric value {df[col].iloc[i]!r} on line {line_numbers[i]}; "
                "expected a number or an empty cell"
            )
        df[col] = numbers.astype("float64")
    seeds = df["seed"].to_numpy()
    bad_seed = ~np.isfinite(seeds) | (seeds != np.round(seeds))
    if bad_seed.any():
        i = int(np.flatnonzero(bad_seed)[0])
        raw = records[i][header.index("seed")].strip()
        shown = repr(raw) if raw else "empty"
        raise LeaderboardError(f"{p}: seed on line {line_numbers[i]} is {shown}; expected an integer")
    df["seed"] = df["seed"].astype("int64")
    no_algo = (df["algo"].str.strip() == "").to_numpy()
    if no_algo.any():
        i = int(np.flatnonzero(no_algo)[0])
        raise LeaderboardError(f"{p}: algo is empty on line {line_numbers[i]}; expected an algorithm name")
    df.attrs["source"] = str(p.resolve())
    return df


# ----------------------------------------------------------------------------------------------
# Summaries
# ----------------------------------------------------------------------------------------------


def _latest_runs(df: pd.DataFrame) -> pd.DataFrame:
    """Keep one row per (experiment, algo, seed): the last one, i.e. the most recently appended.

    A re-run of the same seed is not an independent sample; counting both would shrink the CIs.

    :param df: Leaderboard rows.
    :returns: Deduplicated rows in file order.
    """
    return df.drop_duplicates(subset=["experiment", "algo", "seed"], keep="last")


def summarize(
    df: pd.DataFrame,
    metric: str = "score",
    reps: int = 2000,
    seed: int = 0,
    *,
    confidence: float = 0.95,
    higher_is_better: bool | None = None,
) -> pd.DataFrame:
    """Aggregate the runs of each (experiment, algo): n_seeds, mean, IQM, their CIs and the std.

    The intervals are stratified-bootstrap percentile intervals over seeds
    (:func:`ind_sb3.stats.aggregate_runs`); with one seed they collapse to the point. If the same
    (experiment, algo, seed) appears more than once, only its last row counts. Rows whose metric is
    missing (NaN) are left out, so ``n_seeds`` is the number of runs actually aggregated.

    Rows are grouped by experiment (in order of first appearance) and, within each, ranked best first
    by IQM (ties broken by mean, then algo name): descending, except for :data:`LOWER_IS_BETTER`
    metrics such as ``crash_rate``, unless ``higher_is_better`` says otherwise.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :param metric: Numeric column to aggregate.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed (the same for every group, so results are reproducible).
    :param confidence: Interval coverage in ``(0, 1)``.
    :param higher_is_better: Ranking direction; ``None`` picks it from the metric.
    :returns: Columns experiment, rank, algo, n_seeds, mean, mean_ci_low, mean_ci_high, iqm,
        iqm_ci_low, iqm_ci_high, std; ``attrs`` records metric, confidence, reps, seed and direction.
    :raises LeaderboardError: If a needed column is missing or the metric is not numeric.
    :raises ValueError: If ``reps < 1`` or ``confidence`` is outside ``(0, 1)``.
    """
    if reps < 1:
        raise ValueError(f"reps must be a positive integer, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    needed = ["experiment", "algo", "seed", metric]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise LeaderboardError(
            f"cannot summarize: missing columns {', '.join(missing)}; expected leaderboard rows with "
            f"experiment, algo, seed and the metric (one of {', '.join(METRIC_COLUMNS)})"
        )
    # An empty frame built without dtypes has object columns; it simply summarizes to no rows.
    if len(df) and not pd.api.types.is_numeric_dtype(df[metric]):
        raise LeaderboardError(f"cannot summarize: column {metric} is not numeric; expected numbers")
    from ind_sb3.stats import aggregate_runs

    higher = metric not in LOWER_IS_BETTER if higher_is_better is None else higher_is_better

    runs = _latest_runs(df)
    runs = runs[np.isfinite(pd.to_numeric(runs[metric]).to_numpy(dtype=np.float64))]
    out_rows: list[dict[str, Any]] = []
    for experiment in pd.unique(runs["experiment"]):
        in_experiment = runs[runs["experiment"] == experiment]
        rows = []
        for algo, group in in_experiment.groupby("algo", sort=False):
            summary = aggregate_runs(group[metric].to_numpy(dtype=np.float64), reps, confidence, seed)
            rows.append({"experiment": experiment, "algo": algo, "n_seeds": summary.n, **summary.as_dict()})
        sign = -1.0 if higher else 1.0
        rows.sort(key=lambda r: (sign * r["iqm"], sign * r["mean"], str(r["algo"])))
        for rank, r in enumerate(rows, start=1):
            r["rank"] = rank
        out_rows.extend(rows)
    result = pd.DataFrame(out_rows, columns=_SUMMARY_COLUMNS)
    result["rank"] = result["rank"].astype("int64")
    result["n_seeds"] = result["n_seeds"].astype("int64")
    result.attrs.update(
        {"metric": metric, "confidence": confidence, "reps": reps, "seed": seed, "higher_is_better": higher}
    )
    return result


def _auto_decimals(values: np.ndarray) -> int:
    """Pick decimals so a whole table reads like ``12.3`` or ``0.052`` consistently.

    :param values: All numbers shown in the table.
    :returns: Number of decimals.
    """
    finite = np.abs(values[np.isfinite(values)])
    largest = float(finite.max()) if finite.size else 0.0
    if largest >= 10:
        return 1
    if largest >= 1:
        return 2
    return 3


def _md_escape(text: Any) -> str:
    """Make ``text`` safe inside a markdown table cell.

    :param text: Cell content.
    :returns: Text with pipes escaped and newlines flattened.
    """
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(summary_df: pd.DataFrame, decimals: int | None = None) -> str:
    """Render a :func:`summarize` result as a plain markdown table, one run group per line.

    Point estimates and intervals are shown as ``12.3 [10.1, 14.2]``. The experiment column is shown
    only when there is more than one experiment.

    :param summary_df: Output of :func:`summarize`.
    :param decimals: Decimals for all numbers; ``None`` chooses from the magnitude of the values.
    :returns: The table, lines joined with ``\\n`` (no trailing newline).
    """
    metric = summary_df.attrs.get("metric", "value")
    pct = f"{100 * summary_df.attrs.get('confidence', 0.95):g}%"
    numeric = summary_df[[c for c in _SUMMARY_COLUMNS if c not in ("experiment", "rank", "algo", "n_seeds")]]
    d = _auto_decimals(numeric.to_numpy(dtype=np.float64).ravel()) if decimals is None else decimals
    with_experiment = summary_df["experiment"].nunique() > 1

    def interval(point: float, low: float, high: float) -> str:
        return f"{point:.{d}f} [{low:.{d}f}, {high:.{d}f}]"

    header = ["rank", *(["experiment"] if with_experiment else []), "algo", "seeds"]
    header += [f"IQM {metric} [{pct} CI]", f"mean {metric} [{pct} CI]", "std"]
    align = ["---:", *([":---"] if with_experiment else []), ":---", "---:", "---:", "---:", "---:"]
    lines = ["| " + " | ".join(_md_escape(h) for h in header) + " |", "| " + " | ".join(align) + " |"]
    for r in summary_df.itertuples(index=False):
        cells = [str(r.rank), *([_md_escape(r.experiment)] if with_experiment else []), _md_escape(r.algo)]
        cells += [
            str(r.n_seeds),
            interval(r.iqm, r.iqm_ci_low, r.iqm_ci_high),
            interval(r.mean, r.mean_ci_low, r.mean_ci_high),
            f"{r.std:.{d}f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Plots
# ----------------------------------------------------------------------------------------------

# A Figure with an explicit Agg canvas instead of pyplot: no global backend switch or pyplot state,
# so plotting here neither disturbs an interactive session nor races with threads.


def _new_figure(width: float, height: float) -> Figure:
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


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG, creating parent directories.

    :param fig: Figure.
    :param path: Output file.
    :returns: The output path.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png", dpi=120)
    return out


def _group_label(experiment: Any, algo: Any, several_experiments: bool) -> str:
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
    group with one seed shows only the tick).

    :param summary_df: Output of :func:`summarize`.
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
    n = len(summary_df)
    fig = _new_figure(11.0, 1.6 + 0.55 * n)
    axes = fig.subplots(1, 2, sharey=True)
    colors = [f"C{i % 10}" for i in range(n)]
    ys = np.arange(n)[::-1]  # first (best) row at the top
    panels = [("IQM", "iqm"), ("Mean", "mean")]
    for ax, (name, key) in zip(axes, panels, strict=True):
        for y, color, r in zip(ys, colors, summary_df.itertuples(index=False), strict=True):
            low, high, point = getattr(r, f"{key}_ci_low"), getattr(r, f"{key}_ci_high"), getattr(r, key)
            ax.barh(y, high - low, left=low, height=0.6, color=color, alpha=0.35, edgecolor=color)
            ax.plot([point, point], [y - 0.3, y + 0.3], color=color, linewidth=3)
            ax.plot([point, point], [y - 0.3, y + 0.3], color="black", linewidth=0.8)
        # Bars pin the autoscaled limits to their edges (sticky edges), so pad the range by hand.
        lo = float(np.nanmin(summary_df[f"{key}_ci_low"].to_numpy(dtype=np.float64)))
        hi = float(np.nanmax(summary_df[f"{key}_ci_high"].to_numpy(dtype=np.float64)))
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 1e-3)
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_title(f"{name} ({pct} CI)")
        ax.set_xlabel(f"{metric} [{_UNITS.get(metric, 'value')}]")
        ax.grid(axis="x", alpha=0.3)
        ax.set_axisbelow(True)
    labels = [
        f"{_group_label(r.experiment, r.algo, several)}  (n={r.n_seeds})" for r in summary_df.itertuples(index=False)
    ]
    axes[0].set_yticks(ys, labels)
    axes[0].set_ylim(-0.7, n - 0.3)
    direction = "higher is better" if higher else "lower is better"
    default = f"{metric} over seeds: IQM and mean, {pct} stratified-bootstrap CIs ({direction})"
    fig.suptitle(title if title is not None else default)
    return _save(fig, path)


def _resolve_run_dir(run_dir: str, root: Path | None) -> Path | None:
    """Find the episodes.csv of a run, trying ``run_dir`` as given, then relative to ``root``.

    :param run_dir: Value of the run_dir column.
    :param root: Project root for relative paths, if known.
    :returns: Path of the episodes.csv, or ``None`` if the run has none (e.g. a baseline).
    """
    if not run_dir.strip():
        return None
    given = Path(run_dir)
    candidates = [given] if given.is_absolute() or root is None else [given, root / given]
    for candidate in candidates:
        episodes = candidate / "episodes.csv"
        if episodes.is_file():
            return episodes
    return None


def _joint_curve(episodes_csv: Path, window: int) -> np.ndarray:
    """Per-episode joint score (mean over agents) of one run, smoothed by a trailing moving average.

    :param episodes_csv: One row per episode per agent with columns episode, agent, score, ...
    :param window: Moving-average width in episodes; the first ``window - 1`` points average fewer.
    :returns: Smoothed joint score per episode, in episode order.
    :raises LeaderboardError: If the file can't be read or lacks the needed columns.
    """
    expected = f"expected columns {', '.join(_EPISODE_COLUMNS)} (one row per episode per agent)"
    try:
        episodes = pd.read_csv(episodes_csv)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LeaderboardError(f"{episodes_csv}: cannot read ({message}); {expected}") from None
    missing = [c for c in _EPISODE_COLUMNS if c not in episodes.columns]
    if missing:
        raise LeaderboardError(f"{episodes_csv}: missing columns {', '.join(missing)}; {expected}")
    scores = pd.to_numeric(episodes["score"], errors="coerce")
    if scores.isna().any():
        raise LeaderboardError(f"{episodes_csv}: column score has non-numeric or empty values; {expected}")
    joint = scores.groupby(episodes["episode"], sort=True).mean()
    return joint.rolling(window, min_periods=1).mean().to_numpy(dtype=np.float64)


def plot_learning_curves(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    window: int = 20,
    *,
    root: str | os.PathLike[str] | None = None,
) -> list[str]:
    """Plot training curves: per group, the mean over seeds of the smoothed joint score, with a band.

    For every run whose ``run_dir`` holds an ``episodes.csv``, the joint score of each training
    episode (mean over agents) is smoothed with a trailing moving average of ``window`` episodes.
    The runs of a group are cut to the shortest one, so every point averages the same seeds, and
    shown as their mean with a shaded 95 % interval of mean ± 1.96 standard errors over seeds (no
    band for a single seed). Rows without an episodes.csv, such as baselines, are skipped silently.
    If no run has one, the PNG says so instead of staying blank.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :param path: PNG file to write.
    :param window: Moving-average width in episodes (>= 1).
    :param root: Where relative run dirs are looked up if not found as given; defaults to the
        parent of the directory of ``df.attrs["source"]`` (the project root), if known.
    :returns: Labels of the groups that got a curve, in plotting order.
    :raises ValueError: If ``window < 1``.
    :raises LeaderboardError: If an existing episodes.csv is malformed.
    """
    from matplotlib.patches import Patch

    if window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    if root is not None:
        root_dir: Path | None = Path(root)
    elif "source" in df.attrs:
        root_dir = Path(df.attrs["source"]).parent.parent
    else:
        root_dir = None

    runs = _latest_runs(df)
    several = runs["experiment"].nunique() > 1
    curves: dict[str, list[np.ndarray]] = {}
    for (experiment, algo), group in runs.groupby(["experiment", "algo"], sort=False):
        for run_dir in group["run_dir"]:
            episodes = _resolve_run_dir("" if pd.isna(run_dir) else str(run_dir), root_dir)
            if episodes is None:
                continue
            curve = _joint_curve(episodes, window)
            if curve.size:
                curves.setdefault(_group_label(experiment, algo, several), []).append(curve)

    fig = _new_figure(10.0, 6.0)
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
    if curves:
        handles.append(Patch(color="grey", alpha=0.3, label="shaded: 95% CI, mean ± 1.96 SEM over seeds"))
        ax.legend(handles=handles, loc="best", fontsize="small")
    else:
        ax.text(
            0.5,
            0.5,
            "No learning curves: no run has a run_dir with episodes.csv\n(baselines are skipped)",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
    ax.set_xlabel("training episode")
    ax.set_ylabel("joint score (mean over agents of episode return)")
    ax.set_title(f"Learning curves: joint training score, moving average over {window} episodes")
    ax.grid(alpha=0.3)
    _save(fig, path)
    return list(curves)


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------


def _positive_int(text: str) -> int:
    """Parse a positive integer argument.

    :param text: Command-line text.
    :returns: The integer.
    :raises argparse.ArgumentTypeError: If it is not an integer >= 1.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _build_parser() -> ArgumentParser:
    """Build the CLI parser.

    :returns: The parser.
    """
    parser = ArgumentParser(
        prog="python -m ind_sb3.leaderboard",
        description="Rank the runs of a leaderboard CSV by IQM with stratified-bootstrap CIs and plot them.",
    )
    parser.add_argument("leaderboard", type=Path, help="leaderboard CSV written by ind_sb3.leaderboard.append_row")
    parser.add_argument("--metric", default="score", choices=METRIC_COLUMNS, help="column to rank by (default: score)")
    parser.add_argument("--out", type=Path, default=None, help="directory for the PNGs (default: next to the CSV)")
    parser.add_argument("--reps", type=_positive_int, default=2000, help="bootstrap replicates (default: 2000)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: 0)")
    parser.add_argument(
        "--window",
        type=_positive_int,
        default=20,
        help="learning-curve moving average, episodes (default: 20)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI: print the ranked markdown table, write the interval and learning-curve PNGs.

    :param argv: Arguments without the program name; ``None`` reads ``sys.argv[1:]``.
    :returns: 0 on success, 2 on bad input (after one ``error: ...`` line on stderr).
    """
    try:
        args = _build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already reported in one line
        return exc.code if isinstance(exc.code, int) else 2
    source: Path = args.leaderboard
    try:
        df = read_leaderboard(source)
        if df.empty:
            raise LeaderboardError(f"{source}: has a header but no runs; expected at least one row")
        summary = summarize(df, metric=args.metric, reps=args.reps, seed=args.seed)
        if summary.empty:
            raise LeaderboardError(f"{source}: no run has a value for {args.metric}; expected at least one number")
        out_dir: Path = args.out if args.out is not None else source.parent
        intervals_png = plot_intervals(summary, out_dir / f"{source.stem}_intervals.png")
        curves_png = out_dir / f"{source.stem}_curves.png"
        plot_learning_curves(df, curves_png, window=args.window)
    except LeaderboardError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write the plots: {exc}; expected a writable --out directory", file=sys.stderr)
        return 2
    print(to_markdown(summary))
    print()
    print(
        f"IQM = interquartile mean; [{100 * summary.attrs['confidence']:g}% CI] = stratified-bootstrap "
        f"percentile interval over seeds ({args.reps} reps, seed {args.seed}); ranked by IQM, "
        f"{'higher' if summary.attrs['higher_is_better'] else 'lower'} is better."
    )
    print(f"intervals plot: {intervals_png}")
    print(f"learning curves: {curves_png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
