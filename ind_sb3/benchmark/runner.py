"""Running cells: in a pool of local worker processes or as tasks on a Ray cluster
(:mod:`ind_sb3.distributed`); the driver appends every row to its board as its cell finishes, and writes the run
folders Ray tasks return.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
from pathlib import Path
from typing import Any

import yaml
from tqdm import tqdm

from ind_sb3.benchmark.boards import board_path
from ind_sb3.benchmark.cells import Cell
from ind_sb3.benchmark.row import _cell_task, cell_rows
from ind_sb3.config import load_yaml
from ind_sb3.distributed.local import run_local
from ind_sb3.distributed.ray_cluster import run_on_cluster
from ind_sb3.results.board_io import append_row, read_leaderboard
from ind_sb3.results.markdown import to_markdown
from ind_sb3.results.ranking import summarize
from ind_sb3.results.run_folder import unpack_run_folder


def run_cell(cell: Cell, out: str, leaderboards: str, leaderboard: str | None = None) -> list[dict[str, Any]]:
    """Train (learners) and evaluate one cell, then append its rows (:func:`~ind_sb3.benchmark.row.cell_rows`) to
    :func:`~ind_sb3.benchmark.boards.board_path`."""
    rows = cell_rows(cell, out)
    for row in rows:
        append_row(board_path(cell, leaderboards, leaderboard), row)
    return rows


def resolved_text(config_path: str) -> str:
    """An experiment YAML as one self-contained text, its ``base:`` chain merged in: what a Ray task on another
    machine, without the project's experiments/ folder, reads."""
    return yaml.safe_dump(load_yaml(config_path), sort_keys=False)


def _returned_rows(result: Any, out: Path) -> list[dict[str, Any]]:
    """A finished job's rows; a Ray task's run folder, when it returns one, written under the driver's ``out``."""
    if not isinstance(result, tuple):
        return result
    rows, relative, files = result
    if relative is None:
        return rows
    returned = str(unpack_run_folder(out / relative, files))
    return [{**row, "run_dir": returned} for row in rows]


def run_cells(todo: list[Cell], args: argparse.Namespace) -> int:
    """Run the cells on the chosen backend; the driver appends every row. Returns the number of failed cells."""
    failures = 0
    bar = tqdm(total=len(todo), unit="cell", disable=args.no_progress, file=sys.stderr, dynamic_ncols=True)

    def done(job: Any, result: Any, error: BaseException | None) -> None:
        nonlocal failures
        cell = job[0] if isinstance(job, tuple) else job
        if error is not None:
            failures += 1
            tqdm.write(f"cell {cell.label} failed: {type(error).__name__}: {error}", file=sys.stderr)
        else:
            rows = _returned_rows(result, Path(args.out))
            for row in rows:
                append_row(board_path(cell, args.leaderboards, args.leaderboard), row)
            row = rows[0]
            bar.set_postfix_str(f"{cell.label}: score {row['score']:.2f}, crash {row['crash_rate']:.0%}")
        bar.update(1)

    if args.ray is not None:
        out = str(Path(args.out).resolve())  # resolved here: the tasks' scratch folders are named after it
        jobs = [
            (dataclasses.replace(cell, config_text=resolved_text(cell.config_path)), out, args.shared_fs)
            for cell in todo
        ]
        run_on_cluster(jobs, _cell_task, done, cpus_per_job=args.cpus_per_cell, max_retries=args.max_retries)
    else:
        run_local(todo, functools.partial(cell_rows, out=args.out), args.workers, done)
    bar.close()
    return failures


def print_boards(boards: list[Path]) -> None:
    """Each board's ranked table, as the leaderboard command prints it first."""
    for path in boards:
        if path.exists():
            print(f"\n## {path}\n")
            print(to_markdown(summarize(read_leaderboard(path))))
