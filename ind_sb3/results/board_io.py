"""Leaderboard files: concurrent-safe appends, validated reads, and rewriting older boards in the current format.

Many training processes append to the same board at once; :func:`append_row` serializes them with a lock file
(``<board>.lock``) and replaces the file atomically, so readers never see a torn row. A board of an older format
version (:mod:`ind_sb3.results.schema`) is read through the migrations in memory, and rewritten in the current
format by the first write to it, under the same lock (:func:`append_row`, :func:`migrate_board`).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd
from filelock import FileLock

from ind_sb3.results.atomic import atomic_write_bytes
from ind_sb3.results.provenance import BoardProvenance
from ind_sb3.results.schema import (
    LEADERBOARD_COLUMNS,
    NO_TRAINING,
    NUMERIC_COLUMNS,
    SCHEMA_COLUMN,
    SCHEMA_VERSION,
    LeaderboardError,
    RowProvenance,
    TextRow,
    derived_budget,
    header_version,
    is_budget,
    required_columns,
    upgrade_rows,
)

__all__ = [
    "DEFAULT_LOCK_TIMEOUT_S",
    "BoardText",
    "append_row",
    "migrate_board",
    "parse_board",
    "read_leaderboard",
]

#: How long :func:`append_row` waits for another writer before giving up.
DEFAULT_LOCK_TIMEOUT_S: Final[float] = 120.0


# ----------------------------------------------------------------------------------------------
# Parsing and migrating the text
# ----------------------------------------------------------------------------------------------


@dataclass
class BoardText:
    """A board's rows as text, in the current format."""

    columns: list[str]
    """:data:`~ind_sb3.results.schema.LEADERBOARD_COLUMNS`, then the file's extra columns."""
    rows: list[TextRow]
    lines: list[int]
    """The line each row starts on in the file, for messages."""
    version: int
    """The format version the file was written in."""


def _expected() -> str:
    return f"expected a leaderboard CSV with header: {','.join(LEADERBOARD_COLUMNS)}"


def parse_board(text: str, source: Path, provenance: RowProvenance | None = None) -> BoardText:
    """Split a board's text into rows and bring them to the current format
    (:func:`ind_sb3.results.schema.upgrade_rows`).

    Cells are kept as text, so that rewriting a board changes only what a migration changes.

    :param text: The file's content.
    :param source: The file, for messages and (without ``provenance``) for looking up what migrations need.
    :param provenance: Where migrations look up what older rows do not say; ``None``: the board's own
        (:class:`ind_sb3.results.provenance.BoardProvenance`), made only when a migration runs.
    :returns: The rows.
    :raises LeaderboardError: If it is not a CSV, lacks columns of every format version, has duplicated columns,
        a row without one field per column, or a ``schema`` cell that is not the file's version.
    """
    reader = csv.reader(io.StringIO(text, newline=""))
    records: list[list[str]] = []
    lines: list[int] = []
    try:
        header = next(reader)
        start = reader.line_num + 1
        for record in reader:
            if record:  # blank lines carry no run
                records.append(record)
                lines.append(start)
            start = reader.line_num + 1
    except csv.Error as exc:
        raise LeaderboardError(
            f"{source}: not a valid CSV near line {reader.line_num} ({exc}); {_expected()}"
        ) from None

    version, missing = header_version(header)
    if not version:
        raise LeaderboardError(f"{source}: missing required columns {', '.join(missing)}; {_expected()}")
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        raise LeaderboardError(f"{source}: duplicated columns {', '.join(duplicated)}; {_expected()}")
    for record, line in zip(records, lines, strict=True):
        if len(record) != len(header):
            raise LeaderboardError(
                f"{source}: line {line} has {len(record)} fields but the header has {len(header)}; "
                "expected one field per column (the row is torn or hand-edited)"
            )
    rows = [dict(zip(header, record, strict=True)) for record in records]
    if SCHEMA_COLUMN in header:
        for row, line in zip(rows, lines, strict=True):
            cell = row[SCHEMA_COLUMN].strip()
            if cell.isdigit() and int(cell) > SCHEMA_VERSION:
                raise LeaderboardError(
                    f"{source}: line {line} is of board format {cell}, written by a newer ind_sb3; expected "
                    f"format {SCHEMA_VERSION} or older (upgrade ind_sb3 to read it)"
                )
            if cell not in ("", str(version)):
                raise LeaderboardError(
                    f"{source}: {SCHEMA_COLUMN} on line {line} is {cell!r}; expected {version}, the format of "
                    "the file's header"
                )
    if version < SCHEMA_VERSION:
        if provenance is None:
            provenance = BoardProvenance(source)
        rows = upgrade_rows(rows, version, provenance)
    for row in rows:
        row[SCHEMA_COLUMN] = str(SCHEMA_VERSION)
    extra = [c for c in header if c not in required_columns(version) and c != SCHEMA_COLUMN]
    return BoardText([*LEADERBOARD_COLUMNS, *extra], rows, lines, version)


def _read_text(p: Path) -> str:
    """A board file's text, or one line saying why it cannot be one.

    :param p: The file.
    :returns: Its text.
    :raises LeaderboardError: If it is missing, not a regular file, not UTF-8 or empty.
    """
    if not p.exists():
        raise LeaderboardError(f"{p}: no such file; {_expected()}")
    if not p.is_file():
        raise LeaderboardError(f"{p}: not a regular file; {_expected()}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise LeaderboardError(f"{p}: not a text CSV (invalid UTF-8 at byte {exc.start}); {_expected()}") from None
    if not text.strip():
        raise LeaderboardError(f"{p}: file is empty; {_expected()}")
    return text


# ----------------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------------


def _check_keys(row: Mapping[str, Any]) -> None:
    """Raise unless ``row`` has exactly the keys of :data:`LEADERBOARD_COLUMNS` (``schema`` may be left out).

    :param row: Candidate row.
    :raises ValueError: Naming the unknown and missing keys and listing the accepted ones.
    """
    unknown = sorted(str(k) for k in row if k not in LEADERBOARD_COLUMNS)
    missing = [c for c in LEADERBOARD_COLUMNS if c not in row and c != SCHEMA_COLUMN]
    if unknown or missing:
        parts = []
        if unknown:
            parts.append(f"unknown keys {unknown}")
        if missing:
            parts.append(f"missing keys {missing}")
        raise ValueError(
            f"leaderboard row has {' and '.join(parts)}; accepted keys (all required but {SCHEMA_COLUMN}): "
            f"{', '.join(LEADERBOARD_COLUMNS)}"
        )
    if row.get(SCHEMA_COLUMN) not in (None, "", SCHEMA_VERSION, str(SCHEMA_VERSION)):
        raise ValueError(f"leaderboard row has {SCHEMA_COLUMN}={row[SCHEMA_COLUMN]!r}; expected {SCHEMA_VERSION}")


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


def _atomic_write(target: Path, data: bytes) -> None:
    """Replace ``target`` with ``data`` so that readers see either the old or the new file, whole, and the
    rename is on disk when this returns; the board keeps its permission bits (a new one is readable by others).

    :param target: File to replace.
    :param data: Full new content.
    """
    mode = (target.stat().st_mode & 0o777) if target.exists() else 0o644
    atomic_write_bytes(target, data, sync_dir=True, mode=mode)


def _current_content(existing: bytes, target: Path, provenance: RowProvenance | None) -> tuple[bytes, int]:
    """A board's content in the current format: as it is when it has the current header, else rewritten.

    :param existing: The board's content (not empty).
    :param target: The board.
    :param provenance: For the migrations (see :func:`parse_board`).
    :returns: The content, ending in a newline, and the format version it was written in.
    :raises ValueError: If the board is malformed (a :class:`LeaderboardError`).
    """
    first_line = existing.split(b"\n", 1)[0].decode("utf-8", errors="replace")
    if next(csv.reader([first_line]), []) == LEADERBOARD_COLUMNS:
        # The current header; a later format with the same columns would still say so in its rows.
        schema_at = LEADERBOARD_COLUMNS.index(SCHEMA_COLUMN)
        records = csv.reader(io.StringIO(existing.decode("utf-8", errors="replace"), newline=""))
        newer = {r[schema_at] for r in records if len(r) > schema_at and r[schema_at].isdigit()}
        newer = {cell for cell in newer if int(cell) > SCHEMA_VERSION}
        if newer:
            raise LeaderboardError(
                f"{target}: cannot append: rows of board format {min(newer)}, written by a newer ind_sb3; expected "
                f"format {SCHEMA_VERSION} or older (upgrade ind_sb3 to write to it)"
            )
        return existing if existing.endswith(b"\n") else existing + b"\n", SCHEMA_VERSION
    try:
        board = parse_board(existing.decode("utf-8"), target, provenance)
    except (LeaderboardError, UnicodeDecodeError) as exc:
        # Appending under a different header would silently shift every value into the wrong column.
        raise LeaderboardError(
            f"{target}: cannot append: {exc}; expected a board with header {','.join(LEADERBOARD_COLUMNS)} "
            "or one of its older formats"
        ) from None
    lines = [_csv_line(board.columns)]
    lines += [_csv_line([row.get(c, "") for c in board.columns]) for row in board.rows]
    return b"".join(lines), board.version


def append_row(
    path: str | os.PathLike[str], row: Mapping[str, Any], *, timeout: float = DEFAULT_LOCK_TIMEOUT_S
) -> None:
    """Append one run to a leaderboard CSV; safe for many processes and threads at once.

    Under a :class:`filelock.FileLock` on ``path + ".lock"`` the whole new content (existing rows plus
    this one, with the header first if the file is new or empty) is written to a temp file in the
    same directory, fsynced and moved over ``path`` with :func:`os.replace`. A writer killed at any
    point therefore leaves either the old or the new file, never a torn row, and the OS drops its
    lock. Each append rewrites the file, which is fine for leaderboards of thousands of rows.

    A board of an older format is rewritten in the current one with this row (see :func:`migrate_board`).

    :param path: Leaderboard CSV; missing parent directories are created.
    :param row: One value per :data:`LEADERBOARD_COLUMNS` key (``schema`` may be left out); ``None`` writes an
        empty cell.
    :param timeout: Seconds to wait for the lock held by another writer.
    :raises ValueError: If ``row`` has unknown or missing keys, or ``path`` is not a board (another header, torn
        rows).
    :raises filelock.Timeout: If the lock is not acquired within ``timeout`` (a ``TimeoutError``).
    """
    _check_keys(row)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    record = _csv_line([*(row[c] for c in LEADERBOARD_COLUMNS[:-1]), SCHEMA_VERSION])
    with FileLock(str(target) + ".lock", timeout=timeout):
        existing = target.read_bytes() if target.exists() else b""
        if existing.strip():
            content = _current_content(existing, target, None)[0] + record
        else:
            content = _csv_line(LEADERBOARD_COLUMNS) + record
        _atomic_write(target, content)


def migrate_board(
    path: str | os.PathLike[str],
    *,
    provenance: RowProvenance | None = None,
    timeout: float = DEFAULT_LOCK_TIMEOUT_S,
) -> int:
    """Rewrite a board in the current format, atomically under its lock; a current board is left as it is.

    :param path: The board.
    :param provenance: Where migrations look up what older rows do not say; ``None``: the board's own.
    :param timeout: Seconds to wait for the lock held by another writer.
    :returns: The format version the board was in.
    :raises LeaderboardError: If it is not a board.
    """
    target = Path(path)
    _read_text(target)
    with FileLock(str(target) + ".lock", timeout=timeout):
        existing = target.read_bytes()
        content, version = _current_content(existing, target, provenance)
        if version < SCHEMA_VERSION:
            _atomic_write(target, content)
    return version


# ----------------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------------


def read_leaderboard(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read and validate a leaderboard CSV, in the current format whatever format the file is in.

    The file must have the columns of one format version (:mod:`ind_sb3.results.schema`; extra columns are kept,
    after the current ones), every row must have one field per header column, :data:`NUMERIC_COLUMNS` must hold
    numbers or be empty (read as NaN), ``seed`` must be an integer, ``algo`` non-empty and ``train_budget``
    ``none``, ``<n> episodes`` or ``<n> timesteps``; an empty ``train_budget`` is derived from ``train_episodes``
    (``none`` for 0). Rows of older formats go through the migrations (the file is not changed). Text columns
    stay strings (empty cells are ``""``). The resolved file path is stored in ``df.attrs["source"]`` so that
    relative run directories can be found, the file's format version in ``df.attrs["schema"]``.

    :param path: Leaderboard CSV.
    :returns: One row per run, in file order.
    :raises LeaderboardError: With one line saying what is wrong and what is expected.
    """
    p = Path(path)
    board = parse_board(_read_text(p), p)
    line_numbers = board.lines
    df = pd.DataFrame([[row.get(c, "") for c in board.columns] for row in board.rows], columns=board.columns, dtype=str)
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
        raw = board.rows[i]["seed"].strip()
        shown = repr(raw) if raw else "empty"
        raise LeaderboardError(f"{p}: seed on line {line_numbers[i]} is {shown}; expected an integer")
    df["seed"] = df["seed"].astype("int64")
    df[SCHEMA_COLUMN] = df[SCHEMA_COLUMN].astype("int64")
    no_algo = (df["algo"].str.strip() == "").to_numpy()
    if no_algo.any():
        i = int(np.flatnonzero(no_algo)[0])
        raise LeaderboardError(f"{p}: algo is empty on line {line_numbers[i]}; expected an algorithm name")
    df["train_budget"] = df["train_budget"].str.strip()
    unset = df["train_budget"] == ""
    df.loc[unset, "train_budget"] = [derived_budget(v) for v in df.loc[unset, "train_episodes"]]
    valid = df["train_budget"].map(is_budget)
    if not valid.all():
        i = int(np.flatnonzero(~valid.to_numpy())[0])
        raise LeaderboardError(
            f"{p}: train_budget on line {line_numbers[i]} is {df['train_budget'].iloc[i]!r}; "
            f"expected {NO_TRAINING!r}, '<n> episodes' or '<n> timesteps' (per model)"
        )
    df.attrs["source"] = str(p.resolve())
    df.attrs["schema"] = board.version
    return df
