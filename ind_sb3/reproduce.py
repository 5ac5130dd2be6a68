"""``python -m ind_sb3.reproduce BOARD ALGO --seed S``: make one leaderboard row again and compare it with the board's.

Example::

    python -m ind_sb3.reproduce leaderboards/light_traffic.csv idqn-tuned-fine-obs-ttc-shields --seed 3

The row's cell (experiment YAML, method, seed, training budget, evaluation episodes) is found from the row alone:
the experiment YAML under the project's ``experiments/`` whose cell has the row's identity, config hash included
(:func:`ind_sb3.benchmark.cells.row_cell`; equal config hashes mean equal resolved configs). The cell then trains
and is evaluated exactly as ``python -m ind_sb3.benchmark`` ran it (without the held-out learning curve, which
changes no training: ``tests/test_heldout.py``), into a run folder under ``--out`` and a board of its own there,
``<out>/reproduced.csv``: the committed board is only read. The command prints the board's row and the new one
metric by metric and exits 0 when every metric is equal, 1 when one differs (runs are bit-identical on the same
CPU and package versions; the row's ``versions`` cell says which it was made with), 2 on bad input.

A killed reproduction resumes from its checkpoint when run again with the same ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ind_sb3.benchmark.cells import Cell, row_cell
from ind_sb3.benchmark.runner import run_cell
from ind_sb3.cli import INTERRUPTED, ArgumentParser, command
from ind_sb3.config import ConfigError, closest
from ind_sb3.results.board_io import read_leaderboard
from ind_sb3.results.metrics import METRICS
from ind_sb3.results.ranking import latest_runs
from ind_sb3.results.run_folder import cpu_label
from ind_sb3.results.run_paths import run_folder_name
from ind_sb3.results.schema import LeaderboardError

#: The compared cells of a row: its metrics, rounded as a benchmark writes them.
COMPARED: tuple[str, ...] = (*METRICS, "score_std", "train_episodes", "train_env_steps")


def find_row(board: pd.DataFrame, algo: str, seed: int, config_hash: str | None = None) -> Mapping[str, Any]:
    """The board's row of one cell (the last one, as the rankings count it).

    :param board: Leaderboard rows.
    :param algo: The row's algo (its name on the board).
    :param seed: The row's seed.
    :param config_hash: Needed only where the algo and seed have rows of several cells (config hashes, budgets or
        evaluation sizes).
    :returns: The row.
    :raises ConfigError: If no row, or more than one cell, matches.
    """
    runs = latest_runs(board)
    algos = sorted(set(runs["algo"].astype(str)))
    if algo not in algos:
        raise ConfigError(f"no row of algo {algo!r}{closest(algo, algos)} on the board; its algos: {', '.join(algos)}")
    mine = runs[runs["algo"].astype(str) == algo]
    seeds = sorted({int(s) for s in mine["seed"]})
    mine = mine[mine["seed"].astype(int) == seed]
    if mine.empty:
        raise ConfigError(f"no row of {algo} with seed {seed}; its seeds: {', '.join(map(str, seeds))}")
    if config_hash is not None:
        hashes = sorted(set(mine["config_hash"].astype(str)))
        mine = mine[mine["config_hash"].astype(str) == config_hash]
        if mine.empty:
            raise ConfigError(f"no row of {algo} seed {seed} with config hash {config_hash}; its: {', '.join(hashes)}")
    if len(mine) > 1:
        cells = "; ".join(
            f"--config-hash {r.config_hash} ({r.train_budget}, {int(r.eval_episodes)} evaluation episodes)"
            for r in mine.itertuples()
        )
        raise ConfigError(f"{algo} seed {seed} has rows of {len(mine)} cells; choose one: {cells}")
    return mine.iloc[0].to_dict()


def benchmark_command(cell: Cell, out: Path) -> str:
    """The ``python -m ind_sb3.benchmark`` command that runs the cell alone into ``out``."""
    budget = [f"--episodes {cell.episodes}"] if cell.episodes else []
    budget += [f"--timesteps {cell.timesteps}"] if cell.timesteps else []
    return " ".join(
        [
            f"python -m ind_sb3.benchmark --config {cell.config_path} --algos {cell.method} --seeds {cell.seed}",
            *budget,
            f"--eval-episodes {cell.eval_episodes} --eval-every 0 --out {out} --leaderboard {out / 'reproduced.csv'}",
        ]
    )


def comparison(old: Mapping[str, Any], new: Mapping[str, Any]) -> tuple[list[str], list[str]]:
    """A markdown table of the compared cells of two rows, and the names of those that differ."""
    lines = ["| cell | board | reproduced | |", "| :--- | ---: | ---: | :--- |"]
    differ = []
    for name in COMPARED:
        a: Any = old.get(name)
        b: Any = new.get(name)
        a_missing = a is None or (isinstance(a, float) and pd.isna(a))
        b_missing = b is None or (isinstance(b, float) and pd.isna(b))
        if a_missing and b_missing:
            continue
        same = not a_missing and not b_missing and round(float(a), 6) == round(float(b), 6)
        if not same:
            differ.append(name)
        lines.append(
            f"| {name} | {'' if a_missing else a} | {'' if b_missing else b} | {'equal' if same else 'DIFFERS'} |"
        )
    return lines, differ


def _shown(path: Path) -> Path:
    """``path`` relative to the working directory where it is under it (commands read better), else as it is."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m ind_sb3.reproduce", description=__doc__)
    parser.add_argument("board", help="a leaderboard CSV, e.g. leaderboards/paper.csv")
    parser.add_argument("algo", help="the row's algo, as the board names it (e.g. idqn-tuned)")
    parser.add_argument("--seed", type=int, required=True, help="the row's seed")
    parser.add_argument("--config-hash", help="the row's config hash, where the algo and seed have several cells")
    parser.add_argument(
        "--experiments",
        help="folder of experiment YAMLs to find the row's in (default: experiments/ beside the board's folder)",
    )
    parser.add_argument(
        "--out",
        help="folder of the new run and its board reproduced.csv (default: runs/reproduce/<board>__<algo>__s<seed>"
        "__<time>; an existing one resumes its run)",
    )
    parser.add_argument("--dry-run", action="store_true", help="print the row and its benchmark command, run nothing")
    return parser


@command(errors=(ConfigError, LeaderboardError))
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    board = Path(args.board)
    row, cell = _row_and_cell(board, args)
    cell = dataclasses.replace(cell, eval_every=0)
    out = Path(args.out or Path("runs/reproduce") / run_folder_name(board.stem, args.algo, args.seed))
    print(
        f"row: {board} {row['algo']} seed {args.seed}, {row['train_budget']}, {int(row['eval_episodes'])} evaluation "
        f"episodes, config hash {row['config_hash']}; made at git commit {row.get('git_commit', '?')} with "
        f"{row.get('versions', '?')}"
    )
    print(f"cell: {cell.config_path}, method {cell.method}; the same as\n  {benchmark_command(cell, out)}")
    if args.dry_run:
        return 0
    return _reproduce(cell, row, out)


def _row_and_cell(board: Path, args: argparse.Namespace) -> tuple[Mapping[str, Any], Cell]:
    """The board's row that the command line names, and the cell that made it."""
    if args.seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {args.seed}")
    if not board.is_file():
        raise ConfigError(f"no board {board}; expected a leaderboard CSV such as leaderboards/paper.csv")
    row = find_row(read_leaderboard(board), args.algo, args.seed, args.config_hash)
    experiments = Path(args.experiments) if args.experiments else board.resolve().parent.parent / "experiments"
    if not experiments.is_dir():
        raise ConfigError(f"no folder {experiments} of experiment YAMLs; --experiments DIR names one")
    cell = row_cell(row, _shown(experiments))
    if cell is None:
        raise ConfigError(
            f"no experiment YAML under {experiments} gives this row's identity (config hash "
            f"{row['config_hash']}): its YAML changed or is gone since git commit {row.get('git_commit', '?')}, "
            "which made the row"
        )
    return row, cell


def cpu_note(versions: str) -> str:
    """What a differing learner row may owe to the CPU: the row's (from its ``versions`` cell) against this
    machine's, or that the row does not say (rows written before the cell recorded it)."""
    here = cpu_label()
    recorded = dict(part.split("=", 1) for part in versions.split(";") if "=" in part).get("cpu")
    if recorded is None:
        return (
            f"the row does not record its CPU (this one: {here}); a learner's weights and scores are bit-identical "
            "only on the same kind of CPU, baselines' on any"
        )
    if recorded != here:
        return (
            f"the row was made on {recorded}, this is {here}: a learner's weights and scores are bit-identical only on "
            "the same kind of CPU, baselines' on any"
        )
    return ""


def _reproduce(cell: Cell, row: Mapping[str, Any], out: Path) -> int:
    print(f"training and evaluating into {out} ...", flush=True)
    try:
        (new,) = [
            r for r in run_cell(cell, str(out), str(out), str(out / "reproduced.csv")) if r["algo"] == row["algo"]
        ]
    except KeyboardInterrupt:
        print(f"interrupted: run the same command with --out {out} to resume", file=sys.stderr)
        return INTERRUPTED
    lines, differ = comparison(row, new)
    print("\n".join(lines))
    note = cpu_note(str(row.get("versions", "")))
    if note:
        print(note)
    print(f"\nrun folder: {new['run_dir']}; row: {out / 'reproduced.csv'}")
    if differ:
        print(f"{len(differ)} of the compared cells differ: {', '.join(differ)}")
        return 1
    print("every compared cell is equal: the row is reproduced")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
