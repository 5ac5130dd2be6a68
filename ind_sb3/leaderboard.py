"""CSV leaderboards of runs: concurrent-safe appends, validated reads, summaries, plots and a CLI.

A leaderboard CSV has one row per run with the columns of :data:`LEADERBOARD_COLUMNS`. Many training
processes append to the same file at once; :func:`append_row` serializes them with a lock file and
replaces the file atomically, so readers never see a torn row.

A row's cell is :func:`row_identity`: (experiment, algo, seed, training budget, evaluation episodes,
config hash). Rows of one cell are re-runs and only the last counts; rows that differ in any of these
are different cells. :func:`summarize` aggregates the runs the rliable way (IQM and mean with
stratified-bootstrap intervals, see :mod:`ind_sb3.stats`) in separate rankings per experiment,
evaluation-episode count and training budget: learners trained for different budgets are never ranked
together, and baselines (which do not train, ``train_budget`` ``none``) appear in every budget's ranking.

Command line::

    python -m ind_sb3.leaderboard leaderboards/highway.csv [--metric score] [--out DIR] [--reps N] [--seed S] [--runs]

prints the ranked markdown table(s) and the probability of improvement of each learner over each baseline
(:func:`improvement`), and writes ``<stem>_intervals.png`` (``<stem>_intervals_<metric>.png`` for another
``--metric``) and ``<stem>_curves.png`` next to the CSV (or into ``--out``). The learning curves need the runs'
folders; without them (they are not in git) the curve plot is skipped, and an existing one is left alone. So do the
held-out learning curves ``<stem>_heldout.png`` and the per-agent table and ``<stem>_agents.png``
(:mod:`ind_sb3.leaderboard_runs`).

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
import re
import sys
import tempfile
from collections.abc import Callable, Mapping, Sequence
from contextlib import suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, NamedTuple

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
    "LEGACY_COLUMNS",
    "LOWER_IS_BETTER",
    "METRIC_COLUMNS",
    "NO_TRAINING",
    "NUMERIC_COLUMNS",
    "ROW_IDENTITY",
    "LeaderboardError",
    "RankedMethod",
    "append_row",
    "describe_sets",
    "draw_from_run_folders",
    "find_learning_curves",
    "format_budget",
    "improvement",
    "improvement_markdown",
    "intervals_filename",
    "learner_methods",
    "main",
    "plot_intervals",
    "plot_learning_curves",
    "ranked_methods",
    "read_leaderboard",
    "read_run_csv",
    "row_identity",
    "run_file",
    "runs_markdown",
    "runs_root",
    "summarize",
    "to_markdown",
]

# A list rather than a tuple: ``df[LEADERBOARD_COLUMNS]`` with a tuple would be read by pandas as
# one (MultiIndex) key.
LEADERBOARD_COLUMNS: Final[list[str]] = [
    "experiment",  # experiment (config) name the run belongs to; summaries are made per experiment
    "algo",  # learner or baseline name: dqn, ppo, random, idle, slower, idm, ...
    "seed",  # integer seed of the run (training and evaluation)
    "train_budget",  # planned training budget: "<n> episodes" or "<n> timesteps" (per model); "none" for baselines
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

#: ``train_budget`` of a run that did not train (a baseline); such runs join every budget's ranking.
NO_TRAINING: Final[str] = "none"

#: The header of leaderboards written before ``train_budget`` existed. They are still read, with the budget
#: derived from ``train_episodes`` (every learner on those boards trained for an episode budget, which it
#: completed), and appended to in that format as long as it records the new row exactly, so that writers of
#: the older version can keep appending to them.
LEGACY_COLUMNS: Final[list[str]] = [c for c in LEADERBOARD_COLUMNS if c != "train_budget"]

#: What makes rows comparable, see :func:`row_identity`.
ROW_IDENTITY: Final[list[str]] = ["experiment", "algo", "seed", "train_budget", "eval_episodes", "config_hash"]

_BUDGET_PATTERN: Final[re.Pattern[str]] = re.compile(r"([1-9][0-9]*) (episodes?|timesteps?)")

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
    "train_budget",
    "eval_episodes",
    "rank",
    "algo",
    "config_hash",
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
# Row identity and training budgets
# ----------------------------------------------------------------------------------------------


def format_budget(episodes: int | None = None, timesteps: int | None = None) -> str:
    """The ``train_budget`` cell of a run.

    :param episodes: Budget in shared training episodes, if the run had one.
    :param timesteps: Budget in timesteps per model (SB3's ``total_timesteps``), if the run had one.
    :returns: ``"1000 episodes"``, ``"1 episode"``, ``"50000 timesteps"``, or :data:`NO_TRAINING` when neither
        is given.
    :raises ValueError: If both are given.
    """
    if episodes is not None and timesteps is not None:
        raise ValueError(f"a run has one training budget, got episodes={episodes} and timesteps={timesteps}")
    if episodes is not None:
        return f"{int(episodes)} episode{'' if int(episodes) == 1 else 's'}"
    if timesteps is not None:
        return f"{int(timesteps)} timestep{'' if int(timesteps) == 1 else 's'}"
    return NO_TRAINING


def _derived_budget(train_episodes: Any) -> str:
    """The budget of a row without a ``train_budget`` cell: its training episodes, or none for 0 (a baseline).

    :param train_episodes: The row's train_episodes value (number, text or missing).
    :returns: A ``train_budget`` value.
    """
    try:
        episodes = float(train_episodes)
    except (TypeError, ValueError):
        return NO_TRAINING
    return format_budget(episodes=int(episodes)) if math.isfinite(episodes) and episodes > 0 else NO_TRAINING


def _budget_order(budget: str) -> tuple[int, int, str]:
    """Sort key of budgets: episode budgets, then timestep budgets, each ascending; none last.

    :param budget: A ``train_budget`` value.
    :returns: The key.
    """
    match = _BUDGET_PATTERN.fullmatch(budget)
    if match is None:
        return (2, 0, budget)
    return (0 if match.group(2).startswith("episode") else 1, int(match.group(1)), budget)


def row_identity(row: Mapping[str, Any]) -> tuple[str, str, int, str, int | None, str]:
    """The cell a row belongs to: experiment, algo, seed, training budget, evaluation episodes, config hash.

    Two rows with the same identity are runs of the same job (a re-run; the last one counts); rows that
    differ in any part are different cells, so a 3-episode run never stands in for a 1000-episode one.
    :func:`summarize` deduplicates with it and ``python -m ind_sb3.benchmark`` skips the cells whose
    identity is on the board. Values are normalised so that a row read back from a CSV and the row a
    benchmark cell is about to write compare equal.

    :param row: A leaderboard row (a mapping with the :data:`ROW_IDENTITY` keys).
    :returns: The identity tuple; a missing eval_episodes is ``None``.
    """
    eval_episodes = row["eval_episodes"]
    try:
        evals = float(eval_episodes)
        eval_key: int | None = int(evals) if math.isfinite(evals) else None
    except (TypeError, ValueError):
        eval_key = None
    return (
        str(row["experiment"]),
        str(row["algo"]),
        int(row["seed"]),
        str(row["train_budget"]).strip(),
        eval_key,
        str(row["config_hash"]).strip(),
    )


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


def _upgrade_legacy(existing: bytes, target: Path) -> bytes:
    """Rewrite a :data:`LEGACY_COLUMNS` board in the current format, each row's budget derived from its episodes.

    :param existing: The board's content.
    :param target: The board, for messages.
    :returns: The same rows under the :data:`LEADERBOARD_COLUMNS` header.
    :raises ValueError: If a row does not have one field per column.
    """
    records = [r for r in csv.reader(io.StringIO(existing.decode("utf-8"), newline="")) if r]
    position = LEGACY_COLUMNS.index("seed") + 1
    episodes_at = LEGACY_COLUMNS.index("train_episodes")
    lines = [_csv_line(LEADERBOARD_COLUMNS)]
    for number, record in enumerate(records[1:], start=2):
        if len(record) != len(LEGACY_COLUMNS):
            raise ValueError(f"{target}: cannot add the train_budget column: row {number} is torn or hand-edited")
        lines.append(_csv_line([*record[:position], _derived_budget(record[episodes_at]), *record[position:]]))
    return b"".join(lines)


def append_row(
    path: str | os.PathLike[str], row: Mapping[str, Any], *, timeout: float = DEFAULT_LOCK_TIMEOUT_S
) -> None:
    """Append one run to a leaderboard CSV; safe for many processes and threads at once.

    Under a :class:`filelock.FileLock` on ``path + ".lock"`` the whole new content (existing rows plus
    this one, with the header first if the file is new or empty) is written to a temp file in the
    same directory, fsynced and moved over ``path`` with :func:`os.replace`. A writer killed at any
    point therefore leaves either the old or the new file, never a torn row, and the OS drops its
    lock. Each append rewrites the file, which is fine for leaderboards of thousands of rows.

    A board with the older :data:`LEGACY_COLUMNS` header gets the row in that format when its
    ``train_budget`` is what the format implies (its train_episodes, or none for a baseline); otherwise
    the board is rewritten with the current header first, every older row's budget derived from its
    train_episodes.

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
            if header not in (LEADERBOARD_COLUMNS, LEGACY_COLUMNS):
                # Appending under a different header would silently shift every value into the wrong column.
                raise ValueError(
                    f"{target}: existing header {header} differs from LEADERBOARD_COLUMNS; "
                    f"expected: {', '.join(LEADERBOARD_COLUMNS)}"
                )
            if not existing.endswith(b"\n"):
                existing += b"\n"
            if header == LEGACY_COLUMNS and str(row["train_budget"]) == _derived_budget(row["train_episodes"]):
                content = existing + _csv_line([row[c] for c in LEGACY_COLUMNS])
            elif header == LEGACY_COLUMNS:
                content = _upgrade_legacy(existing, target) + record
            else:
                content = existing + record
        else:
            content = _csv_line(LEADERBOARD_COLUMNS) + record
        _atomic_write(target, content)


# ----------------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------------


def read_leaderboard(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read and validate a leaderboard CSV.

    Every column of :data:`LEADERBOARD_COLUMNS` must be present (extra columns are kept), except
    ``train_budget`` on boards written before it existed (:data:`LEGACY_COLUMNS`), every row
    must have one field per header column, :data:`NUMERIC_COLUMNS` must hold numbers or be empty
    (read as NaN), ``seed`` must be an integer, ``algo`` non-empty and ``train_budget`` ``none``,
    ``<n> episodes`` or ``<n> timesteps``; a missing or empty ``train_budget`` is derived from
    ``train_episodes`` (``none`` for 0). Text columns stay strings (empty cells are ``""``). The resolved
    file path is stored in ``df.attrs["source"]`` so that :func:`plot_learning_curves` can find relative
    run directories.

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

    missing = [c for c in LEADERBOARD_COLUMNS if c not in header and c != "train_budget"]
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
    if "train_budget" not in df.columns:
        df.insert(int(df.columns.get_loc("seed")) + 1, "train_budget", "")
    df["train_budget"] = df["train_budget"].str.strip()
    unset = df["train_budget"] == ""
    df.loc[unset, "train_budget"] = [_derived_budget(v) for v in df.loc[unset, "train_episodes"]]
    valid = df["train_budget"].map(lambda b: b == NO_TRAINING or _BUDGET_PATTERN.fullmatch(b) is not None)
    if not valid.all():
        i = int(np.flatnonzero(~valid.to_numpy())[0])
        raise LeaderboardError(
            f"{p}: train_budget on line {line_numbers[i]} is {df['train_budget'].iloc[i]!r}; "
            f"expected {NO_TRAINING!r}, '<n> episodes' or '<n> timesteps' (per model)"
        )
    df.attrs["source"] = str(p.resolve())
    return df


# ----------------------------------------------------------------------------------------------
# Summaries
# ----------------------------------------------------------------------------------------------


def _with_budget(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with a ``train_budget`` column, derived from ``train_episodes`` where it is missing or empty.

    :param df: Leaderboard rows.
    :returns: ``df`` itself when every row has a budget, else a copy with the budgets filled in.
    """
    if "train_budget" in df.columns and not (df["train_budget"].astype(str).str.strip() == "").any():
        return df
    if "train_episodes" not in df.columns:
        raise LeaderboardError(
            "cannot tell the runs' training budgets: expected a train_budget or train_episodes column"
        )
    out = df.copy()
    if "train_budget" not in out.columns:
        out["train_budget"] = ""
    unset = out["train_budget"].astype(str).str.strip() == ""
    out.loc[unset, "train_budget"] = [_derived_budget(v) for v in out.loc[unset, "train_episodes"]]
    return out


def _latest_runs(df: pd.DataFrame) -> pd.DataFrame:
    """Keep one row per cell (:func:`row_identity`): the last one, i.e. the most recently appended.

    A re-run of the same cell is not an independent sample; counting both would shrink the CIs.

    :param df: Leaderboard rows.
    :returns: Deduplicated rows in file order, each with a train_budget.
    """
    df = _with_budget(df)
    if df.empty:
        return df
    keys = pd.Series([row_identity(r) for r in df[ROW_IDENTITY].to_dict("records")], index=df.index)
    return df[~keys.duplicated(keep="last")]


def _same_value(column: pd.Series, value: Any) -> pd.Series:
    """Rows of ``column`` equal to ``value``, NaN matching NaN.

    :param column: Values.
    :param value: The value to match.
    :returns: Boolean mask.
    """
    if pd.isna(value):
        return column.isna()
    return column == value


def _comparable_sets(runs: pd.DataFrame) -> list[tuple[Any, str, Any, pd.DataFrame]]:
    """Split runs into the sets that may be ranked together.

    Per experiment and evaluation-episode count, one set per training budget (ascending): the learners
    trained for that budget plus the baselines, which do not train. Without learners, the baselines alone.

    :param runs: Deduplicated rows with a train_budget.
    :returns: (experiment, train_budget, eval_episodes, rows) per set, in order.
    """
    sets: list[tuple[Any, str, Any, pd.DataFrame]] = []
    for experiment in pd.unique(runs["experiment"]):
        in_experiment = runs[runs["experiment"] == experiment]
        for eval_episodes in pd.unique(in_experiment["eval_episodes"]):
            rows = in_experiment[_same_value(in_experiment["eval_episodes"], eval_episodes)]
            trained = rows["train_budget"] != NO_TRAINING
            budgets = sorted(pd.unique(rows.loc[trained, "train_budget"]), key=_budget_order) or [NO_TRAINING]
            for budget in budgets:
                sets.append((experiment, str(budget), eval_episodes, rows[~trained | (rows["train_budget"] == budget)]))
    return sets


def summarize(
    df: pd.DataFrame,
    metric: str = "score",
    reps: int = 2000,
    seed: int = 0,
    *,
    confidence: float = 0.95,
    higher_is_better: bool | None = None,
) -> pd.DataFrame:
    """Aggregate the runs of each method: n_seeds, mean, IQM, their CIs and the std, ranked per comparable set.

    The intervals are stratified-bootstrap percentile intervals over seeds
    (:func:`ind_sb3.stats.aggregate_runs`); with one seed they collapse to the point. Rows of the same cell
    (:func:`row_identity`) count once, the last one. Rows whose metric is missing (NaN) are left out, so
    ``n_seeds`` is the number of runs actually aggregated.

    Runs are ranked only against comparable runs: per experiment (in order of first appearance), per
    number of evaluation episodes, and per training budget (ascending), each ranking holding the learners
    of that budget plus every baseline (``train_budget`` ``none``, which does not train). A method is one
    (algo, config_hash): an algo name whose runs have several config hashes in one ranking is shown as
    several methods, never pooled. Within a ranking, best first by IQM (ties broken by mean, then algo
    name): descending, except for :data:`LOWER_IS_BETTER` metrics such as ``crash_rate``, unless
    ``higher_is_better`` says otherwise.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :param metric: Numeric column to aggregate.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed (the same for every group, so results are reproducible).
    :param confidence: Interval coverage in ``(0, 1)``.
    :param higher_is_better: Ranking direction; ``None`` picks it from the metric.
    :returns: Columns experiment, train_budget, eval_episodes, rank, algo, config_hash, n_seeds, mean,
        mean_ci_low, mean_ci_high, iqm, iqm_ci_low, iqm_ci_high, std; ``attrs`` records metric,
        confidence, reps, seed and direction.
    :raises LeaderboardError: If a needed column is missing or the metric is not numeric.
    :raises ValueError: If ``reps < 1`` or ``confidence`` is outside ``(0, 1)``.
    """
    if reps < 1:
        raise ValueError(f"reps must be a positive integer, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    needed = [c for c in ROW_IDENTITY if c != "train_budget"] + [metric]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise LeaderboardError(
            f"cannot summarize: missing columns {', '.join(missing)}; expected leaderboard rows with "
            f"{', '.join(ROW_IDENTITY)} and the metric (one of {', '.join(METRIC_COLUMNS)})"
        )
    # An empty frame built without dtypes has object columns; it simply summarizes to no rows.
    if len(df) and not pd.api.types.is_numeric_dtype(df[metric]):
        raise LeaderboardError(f"cannot summarize: column {metric} is not numeric; expected numbers")
    from ind_sb3.stats import aggregate_runs

    higher = metric not in LOWER_IS_BETTER if higher_is_better is None else higher_is_better

    runs = _latest_runs(df)
    runs = runs[np.isfinite(pd.to_numeric(runs[metric]).to_numpy(dtype=np.float64))]
    out_rows: list[dict[str, Any]] = []
    for experiment, budget, eval_episodes, members in _comparable_sets(runs):
        rows = []
        for (algo, config_hash), group in members.groupby(["algo", "config_hash"], sort=False, dropna=False):
            summary = aggregate_runs(group[metric].to_numpy(dtype=np.float64), reps, confidence, seed)
            rows.append(
                {
                    "experiment": experiment,
                    "train_budget": budget,
                    "eval_episodes": eval_episodes,
                    "algo": algo,
                    "config_hash": config_hash,
                    "n_seeds": summary.n,
                    **summary.as_dict(),
                }
            )
        sign = -1.0 if higher else 1.0
        rows.sort(key=lambda r: (sign * r["iqm"], sign * r["mean"], str(r["algo"]), str(r["config_hash"])))
        for rank, r in enumerate(rows, start=1):
            r["rank"] = rank
        out_rows.extend(rows)
    result = pd.DataFrame(out_rows, columns=_SUMMARY_COLUMNS)
    result["rank"] = result["rank"].astype("int64")
    result["n_seeds"] = result["n_seeds"].astype("int64")
    result["eval_episodes"] = result["eval_episodes"].astype("float64")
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


def _set_keys(summary_df: pd.DataFrame) -> list[tuple[str, Any]]:
    """The (train_budget, eval_episodes) of each summary row; NaN evaluation counts become ``None``.

    :param summary_df: Output of :func:`summarize`.
    :returns: One key per row.
    """
    return [
        (str(b), None if pd.isna(e) else int(e))
        for b, e in zip(summary_df["train_budget"], summary_df["eval_episodes"], strict=True)
    ]


def _method_labels(summary_df: pd.DataFrame) -> list[str]:
    """Each summary row's method name: the algo, plus its config hash where one ranking has the algo twice.

    :param summary_df: Output of :func:`summarize`.
    :returns: One label per row.
    """
    ranking = list(zip(summary_df["experiment"], _set_keys(summary_df), summary_df["algo"], strict=True))
    return [
        f"{algo} [{config_hash}]" if ranking.count(key) > 1 else str(algo)
        for key, algo, config_hash in zip(ranking, summary_df["algo"], summary_df["config_hash"], strict=True)
    ]


def _set_heading(budget: str, eval_episodes: int | None) -> str:
    """Describe one comparable set, e.g. ``training budget 1000 episodes, 100 evaluation episodes per run``.

    :param budget: The set's train_budget.
    :param eval_episodes: The set's evaluation episodes per run.
    :returns: The text.
    """
    trained = "baselines only (no training)" if budget == NO_TRAINING else f"training budget {budget}"
    evaluated = "" if eval_episodes is None else f", {eval_episodes} evaluation episodes per run"
    return trained + evaluated


def to_markdown(summary_df: pd.DataFrame, decimals: int | None = None) -> str:
    """Render a :func:`summarize` result as plain markdown tables, one method per line.

    Point estimates and intervals are shown as ``12.3 [10.1, 14.2]``. The experiment column is shown
    only when a table holds more than one experiment. A summary of several training budgets (or
    evaluation-episode counts) gives one table per budget, each under a bold line naming it, with
    the baselines in every table; a single set gives a single table without that line.

    :param summary_df: Output of :func:`summarize`.
    :param decimals: Decimals for all numbers; ``None`` chooses from the magnitude of the values.
    :returns: The tables, lines joined with ``\\n`` (no trailing newline).
    """
    metric = summary_df.attrs.get("metric", "value")
    pct = f"{100 * summary_df.attrs.get('confidence', 0.95):g}%"
    shown = ["mean", "mean_ci_low", "mean_ci_high", "iqm", "iqm_ci_low", "iqm_ci_high", "std"]
    d = _auto_decimals(summary_df[shown].to_numpy(dtype=np.float64).ravel()) if decimals is None else decimals
    keys = _set_keys(summary_df)
    labels = _method_labels(summary_df)
    set_order = list(dict.fromkeys(keys))

    def interval(point: float, low: float, high: float) -> str:
        return f"{point:.{d}f} [{low:.{d}f}, {high:.{d}f}]"

    blocks = []
    for set_key in set_order or [("", None)]:
        members = [i for i, k in enumerate(keys) if k == set_key]
        with_experiment = summary_df["experiment"].iloc[members].nunique() > 1
        header = ["rank", *(["experiment"] if with_experiment else []), "algo", "seeds"]
        header += [f"IQM {metric} [{pct} CI]", f"mean {metric} [{pct} CI]", "std"]
        align = ["---:", *([":---"] if with_experiment else []), ":---", "---:", "---:", "---:", "---:"]
        lines = ["| " + " | ".join(_md_escape(h) for h in header) + " |", "| " + " | ".join(align) + " |"]
        if len(set_order) > 1:
            lines = [f"**{_md_escape(_set_heading(*set_key))}**", "", *lines]
        for i in members:
            r = summary_df.iloc[i]
            cells = [str(r["rank"]), *([_md_escape(r["experiment"])] if with_experiment else []), _md_escape(labels[i])]
            cells += [
                str(r["n_seeds"]),
                interval(r["iqm"], r["iqm_ci_low"], r["iqm_ci_high"]),
                interval(r["mean"], r["mean_ci_low"], r["mean_ci_high"]),
                f"{r['std']:.{d}f}",
            ]
            lines.append("| " + " | ".join(cells) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


_IMPROVEMENT_COLUMNS: Final[list[str]] = [
    "experiment",
    "train_budget",
    "eval_episodes",
    "learner",
    "baseline",
    "n_learner",
    "n_baseline",
    "probability",
    "ci_low",
    "ci_high",
]


class RankedMethod(NamedTuple):
    """One method of one ranking of :func:`summarize`, with its runs."""

    experiment: Any
    train_budget: str
    eval_episodes: Any
    label: str
    """The method's name as :func:`to_markdown` shows it (``algo`` or ``algo [config hash]``)."""
    runs: pd.DataFrame
    """Its runs: the last row of each cell, with a finite metric."""

    @property
    def trained(self) -> bool:
        return bool((self.runs["train_budget"] != NO_TRAINING).any())


def ranked_methods(
    df: pd.DataFrame, metric: str = "score", *, higher_is_better: bool | None = None
) -> list[RankedMethod]:
    """Every method of every ranking of :func:`summarize` (per experiment, evaluation episodes and training budget,
    baselines in each), in ranking order, with its runs.

    :param df: Leaderboard rows.
    :param metric: The ranked metric.
    :param higher_is_better: Ranking direction; ``None`` picks it from the metric.
    :returns: The methods, set after set.
    """
    summary = summarize(df, metric, reps=1, higher_is_better=higher_is_better)  # only its order and names are used
    runs = _latest_runs(df)
    runs = runs[np.isfinite(pd.to_numeric(runs[metric]).to_numpy(dtype=np.float64))]
    methods = []
    for label, r in zip(_method_labels(summary), summary.itertuples(index=False), strict=True):
        in_set = runs["train_budget"].isin([r.train_budget, NO_TRAINING]) & (runs["experiment"] == r.experiment)
        in_set &= _same_value(runs["eval_episodes"], r.eval_episodes)
        mine = in_set & (runs["algo"] == r.algo) & _same_value(runs["config_hash"], r.config_hash)
        methods.append(RankedMethod(r.experiment, str(r.train_budget), r.eval_episodes, label, runs[mine]))
    return methods


def improvement(
    df: pd.DataFrame,
    metric: str = "score",
    reps: int = 2000,
    seed: int = 0,
    *,
    confidence: float = 0.95,
    higher_is_better: bool | None = None,
) -> pd.DataFrame:
    """Probability of improvement of every learner over every baseline, per comparable set (rliable's definition).

    For a learner X and a baseline Y of one ranking (:func:`summarize`'s sets: experiment, evaluation episodes,
    training budget), the probability that a run of X beats a run of Y on ``metric``
    (:func:`ind_sb3.stats.probability_of_improvement`: the Mann-Whitney U over ``n * m``, ties 1/2; "beats" is
    "lower" for :data:`LOWER_IS_BETTER` metrics), with a stratified-bootstrap interval over runs
    (:func:`ind_sb3.stats.probability_of_improvement_ci`). Methods are named as in :func:`to_markdown`.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :param metric: Numeric column to compare.
    :param reps: Bootstrap replicates.
    :param seed: Bootstrap seed.
    :param confidence: Interval coverage in ``(0, 1)``.
    :param higher_is_better: Direction; ``None`` picks it from the metric.
    :returns: One row per (set, learner, baseline), learners and baselines in their ranking order; empty when no
        set has both.
    """
    from ind_sb3.stats import probability_of_improvement, probability_of_improvement_ci

    higher = metric not in LOWER_IS_BETTER if higher_is_better is None else higher_is_better
    sign = 1.0 if higher else -1.0
    by_set: dict[tuple[Any, str, Any], list[RankedMethod]] = {}
    for method in ranked_methods(df, metric, higher_is_better=higher):
        by_set.setdefault((method.experiment, method.train_budget, method.eval_episodes), []).append(method)
    out_rows: list[dict[str, Any]] = []
    for (experiment, budget, eval_episodes), methods in by_set.items():
        for learner in (m for m in methods if m.trained):
            for baseline in (m for m in methods if not m.trained):
                x = sign * learner.runs[metric].to_numpy(dtype=np.float64)
                y = sign * baseline.runs[metric].to_numpy(dtype=np.float64)
                low, high = probability_of_improvement_ci(x, y, reps=reps, confidence=confidence, seed=seed)
                out_rows.append(
                    {
                        "experiment": experiment,
                        "train_budget": budget,
                        "eval_episodes": eval_episodes,
                        "learner": learner.label,
                        "baseline": baseline.label,
                        "n_learner": x.size,
                        "n_baseline": y.size,
                        "probability": probability_of_improvement(x, y),
                        "ci_low": low,
                        "ci_high": high,
                    }
                )
    result = pd.DataFrame(out_rows, columns=_IMPROVEMENT_COLUMNS)
    result.attrs.update({"metric": metric, "confidence": confidence, "reps": reps, "higher_is_better": higher})
    return result


def improvement_markdown(improvement_df: pd.DataFrame) -> str:
    """Render :func:`improvement` as markdown: per set a table of learners (rows) by baselines (columns), each
    cell ``0.83 [0.61, 1.00]``; under a bold line naming the set when there are several.

    :param improvement_df: Output of :func:`improvement`.
    :returns: The tables (empty text when there is nothing to compare).
    """
    metric = improvement_df.attrs.get("metric", "score")
    pct = f"{100 * improvement_df.attrs.get('confidence', 0.95):g}%"
    relation = ">" if improvement_df.attrs.get("higher_is_better", True) else "<"
    keys = list(zip(improvement_df["experiment"], _set_keys(improvement_df), strict=True))
    set_order = list(dict.fromkeys(keys))
    with_experiment = len({experiment for experiment, _ in set_order}) > 1
    blocks = []
    for experiment, set_key in set_order:
        members = improvement_df[[k == (experiment, set_key) for k in keys]]
        baselines = list(dict.fromkeys(members["baseline"]))
        header = [f"P(learner's {metric} {relation} baseline's) [{pct} CI]", *baselines]
        lines = [
            "| " + " | ".join(_md_escape(h) for h in header) + " |",
            "| " + " | ".join([":---", *["---:"] * len(baselines)]) + " |",
        ]
        if len(set_order) > 1:
            name = (f"{experiment}, " if with_experiment else "") + _set_heading(*set_key)
            lines = [f"**{_md_escape(name)}**", "", *lines]
        for learner, rows in members.groupby("learner", sort=False):
            cells = {r.baseline: f"{r.probability:.2f} [{r.ci_low:.2f}, {r.ci_high:.2f}]" for r in rows.itertuples()}
            n_seeds = int(rows["n_learner"].iloc[0])
            label = _md_escape(f"{learner} ({n_seeds} seed{'' if n_seeds == 1 else 's'})")
            lines.append("| " + " | ".join([label, *(cells.get(b, "") for b in baselines)]) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def describe_sets(summary_df: pd.DataFrame) -> str:
    """One sentence saying which training budgets and evaluation sizes the rankings of a summary are for.

    :param summary_df: Output of :func:`summarize`.
    :returns: The sentence.
    """
    sets = list(dict.fromkeys(_set_keys(summary_df)))
    if len(sets) == 1:
        return f"Runs compared: {_set_heading(*sets[0])} (baselines do not train)."
    return (
        f"{len(sets)} separate rankings, one per training budget and number of evaluation episodes: runs "
        "trained for different budgets are never ranked together; baselines, which do not train, join every "
        "ranking of their number of evaluation episodes."
    )


def runs_markdown(df: pd.DataFrame) -> str:
    """One line per learner run (the last row of each cell): its budget, training steps, evaluation and wall time.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :returns: A markdown table (header only if no run trained).
    """
    runs = _latest_runs(df)
    learners = runs[runs["train_budget"] != NO_TRAINING]
    with_experiment = learners["experiment"].nunique() > 1
    header = [*(["experiment"] if with_experiment else []), "algo", "seed", "train budget", "train env steps"]
    header += ["eval episodes", "score", "crash rate", "spawn crash rate", "wall time [min]"]
    align = [*([":---"] if with_experiment else []), ":---", "---:", "---:", "---:"] + ["---:"] * 5

    def number(value: Any, spec: str) -> str:
        return "" if pd.isna(value) else format(float(value), spec)

    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for r in learners.itertuples(index=False):
        cells = [*([_md_escape(r.experiment)] if with_experiment else []), _md_escape(r.algo), str(r.seed)]
        cells += [_md_escape(r.train_budget), number(r.train_timesteps, ".0f"), number(r.eval_episodes, ".0f")]
        cells += [number(r.score, ".2f"), number(r.crash_rate, ".3f"), number(r.spawn_crash_rate, ".3f")]
        cells.append(number(r.wall_time_s / 60 if not pd.isna(r.wall_time_s) else r.wall_time_s, ".0f"))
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
    group with one seed shows only the tick). A summary of several training budgets or evaluation
    sizes shows its rankings one below the other, each under a bold line naming its set.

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
    keys = _set_keys(summary_df)
    several_sets = len(set(keys)) > 1
    # Top to bottom: per set, a heading line (with several sets) and then its ranked rows.
    slots: list[tuple[str, int | None]] = []
    for row, (set_key, method, r) in enumerate(
        zip(keys, _method_labels(summary_df), summary_df.itertuples(index=False), strict=True)
    ):
        if several_sets and (row == 0 or keys[row - 1] != set_key):
            budget, evals = set_key
            trained = "no training" if budget == NO_TRAINING else f"trained {budget}"
            slots.append((trained + ("" if evals is None else f", eval {evals} episodes"), None))
        slots.append((f"{_group_label(r.experiment, method, several)}  (n={r.n_seeds})", row))
    n = len(slots)
    fig = _new_figure(11.0, 1.6 + 0.55 * n)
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
        ax.set_xlabel(f"{metric} [{_UNITS.get(metric, 'value')}]")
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
    return _save(fig, path)


def run_file(run_dir: Any, root: Path | None, relative: str = "episodes.csv") -> Path | None:
    """Find a file of a run's folder, trying ``run_dir`` as given, then relative to ``root``.

    :param run_dir: Value of the run_dir column (empty or NaN: the run has no folder).
    :param root: Project root for relative paths, if known (see :func:`runs_root`).
    :param relative: The file's path inside the run folder.
    :returns: The file, or ``None`` if the run has none (e.g. a baseline without episodes.csv).
    """
    text = "" if pd.isna(run_dir) else str(run_dir)
    if not text.strip():
        return None
    given = Path(text)
    candidates = [given] if given.is_absolute() or root is None else [given, root / given]
    for candidate in candidates:
        found = candidate / relative
        if found.is_file():
            return found
    return None


def runs_root(df: pd.DataFrame, root: str | os.PathLike[str] | None = None) -> Path | None:
    """Where relative run dirs are looked up if not found as given: ``root``, else the parent of the directory of
    ``df.attrs["source"]`` (the project root for ``<root>/leaderboards/<name>.csv``), if known.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
    :param root: An explicit root.
    :returns: The root, or ``None``.
    """
    if root is not None:
        return Path(root)
    if "source" in df.attrs:
        return Path(df.attrs["source"]).parent.parent
    return None


def learner_methods(df: pd.DataFrame) -> list[tuple[Any, str, str, pd.DataFrame]]:
    """The learner methods of a leaderboard: (experiment, training budget, method, runs), the last row per cell.

    A method is an algo and its config hash, named ``algo [hash]`` where one experiment and budget has the algo
    with several config hashes. Baselines (``train_budget`` ``none``) are left out.

    :param df: Leaderboard rows.
    :returns: One entry per method, in order of first appearance.
    """
    runs = _latest_runs(df)
    learners = runs[runs["train_budget"] != NO_TRAINING]
    hashes_per_algo = learners.groupby(["experiment", "train_budget", "algo"])["config_hash"].nunique(dropna=False)
    methods = []
    for (experiment, algo, config_hash, budget), group in learners.groupby(
        ["experiment", "algo", "config_hash", "train_budget"], sort=False, dropna=False
    ):
        method = f"{algo} [{config_hash}]" if hashes_per_algo[(experiment, budget, algo)] > 1 else str(algo)
        methods.append((experiment, str(budget), method, group))
    return methods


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


def read_run_csv(path: Path, columns: Sequence[str], what: str, numeric: Sequence[str] = ("score",)) -> pd.DataFrame:
    """Read a CSV file of a run folder (episodes.csv, evaluations.csv, eval.csv) for a plot or table.

    :param path: The file.
    :param columns: Columns it must have.
    :param what: What its rows are, for messages.
    :param numeric: Columns converted to float (``True`` / ``False`` become 1 / 0); none may be empty.
    :returns: The rows.
    :raises LeaderboardError: If it cannot be read, lacks a column or has a non-numeric value, in one line.
    """
    expected = f"expected columns {', '.join(columns)} ({what})"
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LeaderboardError(f"{path}: cannot read ({message}); {expected}") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise LeaderboardError(f"{path}: missing columns {', '.join(missing)}; {expected}")
    for column in numeric:
        values = frame[column].replace({"True": 1.0, "False": 0.0}) if frame[column].dtype == object else frame[column]
        frame[column] = pd.to_numeric(values, errors="coerce").astype(float)
        if frame[column].isna().any():
            raise LeaderboardError(f"{path}: column {column} has non-numeric or empty values; {expected}")
    return frame


def find_learning_curves(
    df: pd.DataFrame, root: str | os.PathLike[str] | None = None
) -> tuple[dict[str, list[Path]], list[str]]:
    """Find the training episodes of the learner runs of a leaderboard (the last row of each cell).

    Learners are grouped per (experiment, algo, config hash, training budget): curves of different
    budgets are different groups. Baselines (``train_budget`` ``none``) have no training and are skipped.

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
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
        label = _group_label(experiment, method, several) + (f" @ {budget}" if several_budgets else "")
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

    :param df: Leaderboard rows, e.g. from :func:`read_leaderboard`.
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
    handles.append(Patch(color="grey", alpha=0.3, label="shaded: 95% CI, mean ± 1.96 SEM over seeds"))
    ax.legend(handles=handles, loc="best", fontsize="small")
    ax.set_xlabel("training episode")
    ax.set_ylabel("joint score (mean over agents of episode return)")
    ax.set_title(f"Learning curves: joint training score, moving average over {window} episodes")
    ax.grid(alpha=0.3)
    _save(fig, path)
    return list(curves)


def intervals_filename(stem: str, metric: str) -> str:
    """The interval plot's file name for a metric: ``<stem>_intervals.png`` for the score, else
    ``<stem>_intervals_<metric>.png``, so that plots of different metrics never replace each other.

    :param stem: The leaderboard file's stem.
    :param metric: The ranked metric.
    :returns: The file name.
    """
    return f"{stem}_intervals.png" if metric == "score" else f"{stem}_intervals_{metric}.png"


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
        description="Rank the runs of a leaderboard CSV by IQM with stratified-bootstrap CIs and plot them: "
        "one ranking per training budget (baselines, which do not train, in each).",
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
    parser.add_argument(
        "--runs",
        action="store_true",
        help="also print one line per learner run (training budget and steps, score, crash rates, wall time)",
    )
    return parser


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


def _draw_learning_curves(df: pd.DataFrame, path: Path, window: int) -> str | None:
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


def main(argv: list[str] | None = None) -> int:
    """Run the CLI: print the ranked markdown table(s), write the interval and learning-curve PNGs.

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
        intervals_png = plot_intervals(summary, out_dir / intervals_filename(source.stem, args.metric))
        curves_line = _draw_learning_curves(df, out_dir / f"{source.stem}_curves.png", args.window)
        gain = improvement(df, args.metric, args.reps, args.seed)
        from ind_sb3.leaderboard_runs import agent_results, draw_agent_results, draw_heldout_curves

        heldout_line = draw_heldout_curves(df, out_dir / f"{source.stem}_heldout.png", args.reps, args.seed)
        agents = agent_results(df, args.reps, args.seed)
        agents_line = draw_agent_results(agents, out_dir / f"{source.stem}_agents.png")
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
        f"{'higher' if summary.attrs['higher_is_better'] else 'lower'} is better. {describe_sets(summary)}"
    )
    if not gain.empty:
        print()
        print(
            f"Probability of improvement of each learner over each baseline (rliable's P(X > Y): the share of pairs "
            f"of a learner run and a baseline run that the learner wins on {args.metric}, ties 1/2), with "
            f"[{100 * summary.attrs['confidence']:g}% CI] = stratified-bootstrap interval over runs:"
        )
        print()
        print(improvement_markdown(gain))
    if not agents.table.empty:
        from ind_sb3.leaderboard_runs import agents_markdown

        print()
        print("Per agent (agent_0 spawns rearmost), final evaluations: IQM over seeds [95% CI from 2 seeds on]:")
        print()
        print(agents_markdown(agents.table))
    if args.runs:
        print()
        print(runs_markdown(df))
        print()
    print(f"intervals plot: {intervals_png}")
    for line in (curves_line, heldout_line, agents_line):
        if line is not None:
            print(line)
    return 0


if __name__ == "__main__":
    # The package's own module, not this __main__ copy, so that ind_sb3.leaderboard_runs and this CLI share one
    # LeaderboardError class.
    from ind_sb3.leaderboard import main as _package_main

    raise SystemExit(_package_main())
