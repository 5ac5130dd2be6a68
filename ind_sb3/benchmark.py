"""``python -m ind_sb3.benchmark``: (experiment x method x seed) train-and-evaluate jobs feeding leaderboards.

Example::

    python -m ind_sb3.benchmark --config experiments/paper.yaml \\
        --algos idqn ippo ps-dqn ps-ppo random idle slower idm --seeds 0 1 2 --workers 2

Methods: ``idqn`` / ``ippo`` (independent learners, one SB3 model per agent), any per-agent list such as
``dqn,ppo,dqn``, ``ps-dqn`` / ``ps-ppo`` (one model shared by all agents, through SuperSuit), and the baselines
``random``, ``idle``, ``slower``, ``idm`` (evaluated only; a scenario lists those that apply to it, e.g. racetrack
has no idle or slower meta-action). Learners train on the experiment's budget (or
``--episodes`` / ``--timesteps``) and are evaluated on held-out seeds like the baselines.

Each finished cell appends one row to its experiment's board, ``<leaderboards>/<experiment>.csv``, when it trains
for the experiment YAML's own budget and is evaluated on the default 100 episodes. A cell with another budget
(``--episodes`` / ``--timesteps``) or ``--eval-episodes`` goes to a board of its own,
``<leaderboards>/<experiment>__ep<N>__eval<M>.csv`` (``ts<N>`` for a timesteps budget; only the parts that differ),
so that a quick check never lands in the experiment's committed board; ``--leaderboard FILE`` names the board
instead. A rerun skips the cells whose row is already on their board (same experiment, method, seed, training
budget, evaluation episodes and config hash), so an interrupted benchmark resumes where it stopped.

Learner cells also write a held-out learning curve, ``evaluations.csv`` in their run folder
(:mod:`ind_sb3.learners.heldout`): about ten evaluations per run by default (``--eval-every K`` shared episodes,
``0`` for none), each on ``--curve-episodes`` fixed scenes that neither the final evaluations nor tuning use.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ind_sb3.cells import (
    RULES_OFF_SUFFIX,
    Cell,
    cell_algo_name,
    cell_experiment,
    cell_hash,
    cell_identity,
    method_names,
    parse_method,
    rules_off,
)
from ind_sb3.cli import ArgumentParser
from ind_sb3.config import ConfigError, ExperimentConfig, load_yaml
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.algorithms import algorithms_for, independent_methods, shared_methods
from ind_sb3.learners.heldout import CURVE_EVAL_SEED, DEFAULT_CURVE_EPISODES
from ind_sb3.results.metrics import METRICS
from ind_sb3.results.run_folder import pack_run_folder, unpack_run_folder
from ind_sb3.results.run_paths import RunPaths, run_folder_name, timestamp


def _differences(cell: Cell) -> list[tuple[str, str]]:
    """How a cell's settings differ from its experiment's own: (board-name part, explanation) pairs."""
    from ind_sb3.results.schema import budget_board_part, format_budget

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


def _board_reason(cell: Cell, explicit: bool) -> str:
    """Why a cell's rows go to its board, for the message printed before the cells run."""
    if explicit:
        return "named by --leaderboard"
    reasons = [reason for _, reason in _differences(cell)]
    if not reasons:
        return f"the board of {cell.config_path}"
    return "; ".join(reasons) + f": not the board of {cell.config_path}; --leaderboard FILE chooses the board"


def versions_cell() -> str:
    """A board row's ``versions`` cell: Python, the packages and the CPU, ``name=version`` joined with ``;``."""
    from ind_sb3.results.run_folder import package_versions

    return ";".join(f"{k}={v}" for k, v in package_versions().items())


def run_cell(cell: Cell, out: str, leaderboards: str, leaderboard: str | None = None) -> list[dict[str, Any]]:
    """Train (learners) and evaluate one cell, then append its rows (:func:`cell_rows`) to :func:`board_path`."""
    from ind_sb3.results.board_io import append_row

    rows = cell_rows(cell, out)
    for row in rows:
        append_row(board_path(cell, leaderboards, leaderboard), row)
    return rows


def cell_rows(cell: Cell, out: str) -> list[dict[str, Any]]:
    """Every leaderboard row of one cell: its own (:func:`cell_row`), and for learners that trained and
    were evaluated behind rules, the same models evaluated with the rules switched off on the same scenes
    (algo ``<name>-rules-off``, ``rules`` empty: the learned part alone, ranked with the baselines without rules).

    Runs in a worker process (or a Ray task); the driver appends the rows.
    """
    row = cell_row(cell, out)
    kind, _ = parse_method(cell.method)
    if kind == "baseline" or not row["rules"]:
        return [row]
    from ind_sb3.evaluation.runs import evaluate_run_dir

    exp = cell_experiment(cell)
    start = time.perf_counter()
    _, summary = evaluate_run_dir(
        row["run_dir"], episodes=cell.eval_episodes, seed=cell.seed, overwrite=True, shields=rules_off(exp.env)
    )
    joint = summary["joint"]
    off = {
        **row,
        **{k: round(float(joint[k]), 6) for k in (*METRICS, "score_std")},
        "algo": row["algo"] + RULES_OFF_SUFFIX,
        "rules": "",
        "wall_time_s": round(time.perf_counter() - start, 2),
        "finished_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return [row, off]


def cell_row(cell: Cell, out: str) -> dict[str, Any]:
    """One cell's own leaderboard row: a learner trained (or resumed, or reused when finished) into its run folder
    under ``out`` and evaluated there, or a baseline evaluated into its folder.

    Runs in a worker process (or a Ray task); the driver appends the row.
    """
    import torch

    from ind_sb3.evaluation.runs import evaluate_baseline, evaluate_run_dir, evaluation_dir, write_evaluation
    from ind_sb3.results.run_folder import RunFolder, git_commit

    torch.set_num_threads(1)  # one core per worker: the networks are small, the workers many
    start = time.perf_counter()
    exp = cell_experiment(cell)
    kind, _ = parse_method(cell.method)
    algo_name = cell_algo_name(cell, exp)
    train_episodes = train_steps = 0
    steps_per_s: float | None = None
    earlier_wall = 0.0  # training time spent by earlier (killed) attempts at this cell
    if kind == "baseline":
        folder = RunFolder(Path(out) / exp.name, RunFolder.stem(exp.name, [algo_name], cell.seed))
        result, summary = evaluate_baseline(cell.method, exp, episodes=cell.eval_episodes, seed=cell.seed)
        write_evaluation(
            evaluation_dir(folder.path, cell.seed, cell.eval_episodes),
            result,
            summary,
            {"policy": cell.method, "eval_seed": cell.seed, "episodes": cell.eval_episodes},
        )
    else:
        train_start = time.perf_counter()
        folder, progress, train_time = _train_cell(cell, exp, kind, Path(out), algo_name)
        earlier_wall = train_time - (time.perf_counter() - train_start)
        train_episodes, train_steps = progress
        steps_per_s = round(train_steps / train_time, 2) if train_time > 0 else None
        # The cell is not finished until its row is on the board, so its evaluation may replace an earlier one.
        result, summary = evaluate_run_dir(folder.path, episodes=cell.eval_episodes, seed=cell.seed, overwrite=True)
    joint = summary["joint"]
    row = {
        **cell_identity(cell, exp),
        "train_episodes": train_episodes,
        "train_env_steps": train_steps,
        **{k: round(float(joint[k]), 6) for k in (*METRICS, "score_std")},
        "wall_time_s": round(time.perf_counter() - start + max(earlier_wall, 0.0), 2),
        "steps_per_s": steps_per_s,
        "versions": versions_cell(),
        "git_commit": git_commit(),
        "run_dir": str(folder.path),
        "finished_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return row


CELL_TASK_PID = "task.pid"


def ray_scratch_root(out: str | Path) -> Path:
    """The folder of this machine where the Ray cell tasks of a benchmark writing to ``out`` run and keep their
    checkpoints: ``<temporary directory>/ind_sb3-ray-<uid>/<hash of the resolved out path>``.

    Per user and per driver output folder: a retry of a cell on the same node finds its folder again, while two
    benchmarks with different ``--out`` (or two users) never share one.
    """
    import hashlib
    import tempfile

    digest = hashlib.sha256(str(Path(out).resolve()).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"ind_sb3-ray-{os.getuid()}" / digest


def ray_scratch_dir(cell: Cell, out: str | Path) -> Path:
    """The scratch folder of one cell under :func:`ray_scratch_root`; a task running the cell writes its process
    id into ``CELL_TASK_PID`` there."""
    import hashlib

    identity = hashlib.sha256(f"{cell!r}{cell.config_text}".encode()).hexdigest()[:12]
    return ray_scratch_root(out) / run_folder_name(cell.experiment, cell.method, cell.seed, identity)


def _cell_task(job: tuple[Cell, str, bool]) -> tuple[list[dict[str, Any]], str | None, dict[str, bytes]]:
    """One cell as a Ray task: its rows (:func:`cell_rows`), and (unless the run folders are on a shared
    filesystem) the run folder's path relative to ``out`` and its files, which the driver writes.

    The cell runs in its folder of :func:`ray_scratch_dir` (without a shared filesystem, so that a retry on the
    same node resumes a learner from its checkpoint; the checkpoints stay there), and the task writes its process
    id into that folder's ``CELL_TASK_PID`` while it runs, so that whoever started the benchmark can find the
    processes of its own cells.
    """
    import shutil

    cell, out, shared_fs = job
    work = ray_scratch_dir(cell, out)
    work.mkdir(parents=True, exist_ok=True)
    (work / CELL_TASK_PID).write_text(f"{os.getpid()}\n")
    if shared_fs:
        rows = cell_rows(cell, out)
        shutil.rmtree(work, ignore_errors=True)
        return rows, None, {}
    rows = cell_rows(cell, str(work))
    folder = Path(rows[0]["run_dir"])
    files = pack_run_folder(folder)
    relative = str(folder.relative_to(work))
    shutil.rmtree(work, ignore_errors=True)
    return rows, relative, files


def _write_returned_folder(out: Path, relative: str, files: dict[str, bytes]) -> Path:
    """Write a run folder returned by a Ray task under the driver's ``out``."""
    return unpack_run_folder(out / relative, files)


def resolved_text(config_path: str) -> str:
    """An experiment YAML as one self-contained text, its ``base:`` chain merged in: what a Ray task on another
    machine, without the project's experiments/ folder, reads."""
    return yaml.safe_dump(load_yaml(config_path), sort_keys=False)


def cell_run_dir(cell: Cell, exp: ExperimentConfig, out: Path, algo_name: str) -> Path:
    """A learner cell's run folder: one fixed path per cell, so that a rerun finds (and resumes) it."""
    return out / exp.name / run_folder_name(exp.name, algo_name, cell.seed, cell_hash(cell, exp))


def _train_cell(
    cell: Cell, exp: ExperimentConfig, kind: str, out: Path, algo_name: str
) -> tuple[Any, tuple[int, int], float]:
    """Train a learner cell into its run folder: resume it if a killed run left it unfinished, reuse it if it is
    finished (a kill during the evaluation), else start it. Returns the folder, (episodes, env steps) trained
    and the training wall time.
    """
    from ind_sb3.learners.training import check_resumable
    from ind_sb3.results.run_folder import RunFolder, finished_summary

    path = cell_run_dir(cell, exp, out, algo_name)
    resume = False
    if path.exists():
        summary = finished_summary(path)
        if summary is not None and any(RunPaths(path).models.glob("*.zip")):
            return RunFolder.reopen(path), (int(summary["episodes"]), int(summary["env_steps"])), summary["wall_time_s"]
        try:
            check_resumable(path)
            resume = True
        except ConfigError:  # not resumable (say, edited by hand): keep it, train in a fresh folder beside it
            path = path.with_name(path.name + "__" + timestamp())
    folder = RunFolder.reopen(path) if resume else RunFolder.create(path)
    start = time.perf_counter()
    trained = _train_into(folder, exp, kind, cell, resume=resume)
    wall = trained.progress.wall_time_before + time.perf_counter() - start
    return folder, (trained.progress.episodes, trained.progress.env_steps), wall


def _train_into(folder: Any, exp: ExperimentConfig, kind: str, cell: Cell, resume: bool = False) -> Any:
    """Train a learner into its run folder exactly as the ``python -m ind_sb3.run`` command it records."""
    from ind_sb3.envs.multi_agent import max_episode_steps
    from ind_sb3.learners.heldout import default_eval_every
    from ind_sb3.learners.training import train_into
    from ind_sb3.results.run_folder import run_command

    shared = kind == "shared"
    eval_every = cell.eval_every
    if eval_every is None:
        eval_every = default_eval_every(exp.episodes, exp.timesteps, max_episode_steps(exp.env))
    budget = ["--episodes", str(exp.episodes)] if exp.episodes is not None else ["--timesteps", str(exp.timesteps)]
    argv = ["--config", cell.config_path, "--algo", exp.algo[0] if shared else ",".join(exp.algo)]
    argv += ["--seed", str(exp.seed), *budget, *(["--shared"] if shared else [])]
    argv += ["--eval-every", str(eval_every), "--curve-episodes", str(cell.curve_episodes)]
    # The one `python -m ind_sb3.run` that trains this cell alone, recorded as the folder's command.txt.
    result, _ = train_into(
        folder,
        exp,
        run_command(argv),
        shared=shared,
        resume=resume,
        eval_every=eval_every,
        curve_episodes=cell.curve_episodes,
    )
    return result


def finished_cells(cells: Sequence[Cell], leaderboards: str | Path, leaderboard: str | Path | None = None) -> set[Cell]:
    """The cells whose row is already on their board: same :func:`ind_sb3.results.schema.row_identity`."""
    from ind_sb3.results.board_io import read_leaderboard
    from ind_sb3.results.schema import row_identity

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


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.benchmark",
        description=__doc__,
    )
    parser.add_argument("--config", nargs="+", required=True, help="experiment YAML file(s)")
    parser.add_argument(
        "--algos",
        nargs="+",
        help="methods (default: every learner and the baselines of each experiment's scenario): "
        + " ".join(method_names()),
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="seeds (default: 0 1 2)")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, help="learners' budget in shared episodes (default: the YAML's)")
    budget.add_argument("--timesteps", type=int, help="learners' budget per model in timesteps")
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=DEFAULT_EVAL_EPISODES,
        help=f"evaluation episodes per cell (default {DEFAULT_EVAL_EPISODES})",
    )
    parser.add_argument(
        "--eval-every",
        type=int,
        metavar="K",
        help="learners' held-out learning curve: evaluate every K shared episodes into RUN_DIR/evaluations.csv "
        "(default: about ten points per run, budget // 10; 0: none)",
    )
    parser.add_argument(
        "--curve-episodes",
        type=int,
        default=DEFAULT_CURVE_EPISODES,
        metavar="N",
        help=f"held-out scenes per curve point (default {DEFAULT_CURVE_EPISODES})",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel worker processes (default: number of cores)",
    )
    parser.add_argument("--out", default="runs/benchmark", help="parent of the cells' run folders")
    parser.add_argument(
        "--leaderboards",
        default="leaderboards",
        help="folder of the leaderboard CSVs: <experiment>.csv for the experiment's own budget and 100 evaluation "
        "episodes, <experiment>__ep<N>__eval<M>.csv for other settings (default: leaderboards)",
    )
    parser.add_argument(
        "--leaderboard",
        metavar="FILE",
        help="append every row to this CSV instead (e.g. the experiment's own board for a run at another budget)",
    )
    parser.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="run every cell as a task on a Ray cluster: host:port of its head, 'auto', or without a value "
        "RAY_ADDRESS (else auto); the cluster's token file is named by RAY_AUTH_TOKEN_PATH",
    )
    parser.add_argument("--cpus-per-cell", type=float, default=1, help="with --ray: CPUs reserved per cell")
    parser.add_argument(
        "--max-retries", type=int, default=3, help="with --ray: retries of a cell whose worker or node died"
    )
    parser.add_argument(
        "--shared-fs",
        action="store_true",
        help="with --ray: --out is on a filesystem every node sees; tasks write their run folders there (a "
        "retried cell then resumes from its checkpoint on any node) instead of returning them to the driver",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def plan(args: argparse.Namespace) -> list[Cell]:
    """Validate the command line into the list of cells."""
    for name, value, low in (
        ("--workers", args.workers, 1),
        ("--max-retries", args.max_retries, 0),
        ("--eval-episodes", args.eval_episodes, 1),
        ("--episodes", args.episodes, 1),
        ("--timesteps", args.timesteps, 1),
        ("--eval-every", args.eval_every, 0),
        ("--curve-episodes", args.curve_episodes, 1),
    ):
        if value is not None and value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value}")
    if not args.cpus_per_cell > 0:
        raise ConfigError(f"--cpus-per-cell must be a number > 0, got {args.cpus_per_cell}")
    if args.ray is None and args.shared_fs:
        raise ConfigError("--shared-fs goes with --ray (local workers always share this machine's filesystem)")
    from ind_sb3.evaluation.loop import evaluation_seeds

    evaluation_seeds(0, args.curve_episodes)  # rejects more scenes than an evaluation seed's block holds
    if any(seed < 0 for seed in args.seeds):
        raise ConfigError(f"--seeds must be integers >= 0, got {args.seeds}")
    from ind_sb3.tuning.settings import TUNING_EVAL_SEED  # lazy: the tuning package imports optuna

    reserved = {CURVE_EVAL_SEED: "the held-out learning curve's", TUNING_EVAL_SEED: "tuning's"}
    taken = [seed for seed in args.seeds if seed in reserved]
    if taken:
        raise ConfigError(
            f"--seeds {' '.join(map(str, taken))}: a cell evaluates on its seed's scenes, and those are "
            + " and ".join(f"{reserved[s]} (seed {s})" for s in taken)
            + "; choose other seeds (0 .. 997, or above 999)"
        )
    if args.algos is not None:
        args.algos = list(dict.fromkeys(args.algos))  # a method named twice is one set of cells
        for method in args.algos:
            parse_method(method)
    args.seeds = list(dict.fromkeys(args.seeds))
    from ind_sb3.envs.scenarios import action_space_kind
    from ind_sb3.evaluation.policies import applicable_baselines, check_baseline
    from ind_sb3.learners.training import check_buildable

    cells = []
    for config_path in args.config:
        base = load_experiment(base={**load_yaml(config_path), "episodes": 1, "timesteps": None})
        name = str(base.name)
        methods = args.algos
        if methods is None:  # every learner that takes the experiment's actions, every baseline that applies
            fitting = algorithms_for(action_space_kind(base.env))
            methods = [
                *(m for m, algo in independent_methods().items() if algo in fitting),
                *(m for m, algo in shared_methods().items() if algo in fitting),
                *applicable_baselines(base.env_id, base.env),
            ]
        for method in methods:
            kind, _ = parse_method(method)
            if kind == "baseline":
                try:
                    check_baseline(method, base.env_id, base.env)
                except ConfigError as exc:
                    raise ConfigError(f"{config_path}, method {method}: {exc}") from None
            for seed in args.seeds:
                cell = Cell(
                    str(config_path),
                    name,
                    method,
                    seed,
                    args.episodes,
                    args.timesteps,
                    args.eval_episodes,
                    args.eval_every,
                    args.curve_episodes,
                )
                exp = cell_experiment(cell)  # every cell's config is valid before anything runs
                if kind != "baseline" and seed == args.seeds[0]:  # the seed changes no shape or size
                    try:
                        check_buildable(exp, shared=kind == "shared")
                    except ConfigError as exc:
                        raise ConfigError(f"{config_path}, method {method}: {exc}") from None
                cells.append(cell)
    return cells


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    leaderboards = Path(args.leaderboards)
    try:
        cells = plan(args)
        boards = {cell: board_path(cell, leaderboards, args.leaderboard) for cell in cells}
        done = finished_cells(cells, leaderboards, args.leaderboard)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    todo = [c for c in cells if c not in done]
    first_cell: dict[Path, Cell] = {}
    for cell, board in boards.items():
        first_cell.setdefault(board, cell)
    for board, cell in first_cell.items():
        print(f"rows go to {board} ({_board_reason(cell, args.leaderboard is not None)})", file=sys.stderr)
    where = f"in {args.workers} worker process" + ("es" if args.workers != 1 else "")
    if args.ray is not None and todo:
        from ind_sb3.distributed import ray_cluster

        try:
            address = ray_cluster.connect(args.ray)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        where = f"as tasks on the Ray cluster at {address} ({ray_cluster.cluster_cpus()} CPUs)"
        if args.shared_fs:
            args.out = str(Path(args.out).resolve())  # the tasks do not run in this folder
    print(f"{len(cells)} cells, {len(done)} already on the leaderboard, {len(todo)} to run {where}", file=sys.stderr)
    try:
        failures = _run_all(todo, args)
    except KeyboardInterrupt:
        # Rows are appended whole, one per finished cell; the cells still running were cancelled.
        print(
            "interrupted: the finished cells are on the board; the same command resumes the others "
            "(a learner cell from its last checkpoint)",
            file=sys.stderr,
        )
        return 130
    finally:
        if args.ray is not None and todo:
            ray_cluster.disconnect()
    _print_leaderboards(list(first_cell))
    return 1 if failures else 0


def _run_all(todo: list[Cell], args: argparse.Namespace) -> int:
    """Run the cells on the chosen backend; the driver appends every row. Returns the number of failed cells."""
    from tqdm import tqdm

    from ind_sb3.results.board_io import append_row

    failures = 0
    bar = tqdm(total=len(todo), unit="cell", disable=args.no_progress, file=sys.stderr, dynamic_ncols=True)

    def done(job: Any, result: Any, error: BaseException | None) -> None:
        nonlocal failures
        cell = job[0] if isinstance(job, tuple) else job
        if error is not None:
            failures += 1
            tqdm.write(f"cell {cell.label} failed: {type(error).__name__}: {error}", file=sys.stderr)
        else:
            rows = result
            if isinstance(result, tuple):  # from a Ray task
                rows, relative, files = result
                if relative is not None:
                    returned = str(_write_returned_folder(Path(args.out), relative, files))
                    rows = [{**row, "run_dir": returned} for row in rows]
            for row in rows:
                append_row(board_path(cell, args.leaderboards, args.leaderboard), row)
            row = rows[0]
            bar.set_postfix_str(f"{cell.label}: score {row['score']:.2f}, crash {row['crash_rate']:.0%}")
        bar.update(1)

    if args.ray is not None:
        from ind_sb3.distributed.ray_cluster import run_on_cluster

        out = str(Path(args.out).resolve())  # resolved here: the tasks' scratch folders are named after it
        jobs = [
            (dataclasses.replace(cell, config_text=resolved_text(cell.config_path)), out, args.shared_fs)
            for cell in todo
        ]
        run_on_cluster(jobs, _cell_task, done, cpus_per_job=args.cpus_per_cell, max_retries=args.max_retries)
    else:
        from ind_sb3.distributed.local import run_local

        run_local(todo, functools.partial(cell_rows, out=args.out), args.workers, done)
    bar.close()
    return failures


def _print_leaderboards(boards: list[Path]) -> None:
    from ind_sb3.results.board_io import read_leaderboard
    from ind_sb3.results.markdown import to_markdown
    from ind_sb3.results.ranking import summarize

    for path in boards:
        if path.exists():
            print(f"\n## {path}\n")
            print(to_markdown(summarize(read_leaderboard(path))))


if __name__ == "__main__":
    # Ctrl-C (SIGINT) stops the matrix cleanly however the command was started: Python leaves a SIGINT that the
    # parent ignores (a shell's background job, a CI runner) ignored, and the cells would then run to their end.
    import signal

    signal.signal(signal.SIGINT, signal.default_int_handler)
    raise SystemExit(main())
