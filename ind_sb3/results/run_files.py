"""The files of the run folders a board's rows point to: finding them (``run_dir`` may be relative to the project
root) and reading their CSVs with one-line errors."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ind_sb3.results.run_paths import INSIDE
from ind_sb3.results.schema import LeaderboardError


def run_file(run_dir: Any, root: Path | None, relative: str | Path = INSIDE.episodes) -> Path | None:
    """Find a file of a run's folder, trying ``run_dir`` as given, then relative to ``root``.

    :param run_dir: Value of the run_dir column (empty or NaN: the run has no folder).
    :param root: Project root for relative paths, if known (see :func:`runs_root`).
    :param relative: The file's path inside the run folder (:data:`ind_sb3.results.run_paths.INSIDE`'s).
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

    :param df: Leaderboard rows, e.g. from :func:`ind_sb3.results.board_io.read_leaderboard`.
    :param root: An explicit root.
    :returns: The root, or ``None``.
    """
    if root is not None:
        return Path(root)
    if "source" in df.attrs:
        return Path(df.attrs["source"]).parent.parent
    return None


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
