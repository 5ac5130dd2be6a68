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
(:mod:`ind_sb3.evaluation.heldout`): about ten evaluations per run by default (``--eval-every K`` shared episodes,
``0`` for none), each on ``--curve-episodes`` fixed scenes that neither the final evaluations nor tuning use.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ind_sb3.benchmark.boards import board_path, board_reason, finished_cells
from ind_sb3.benchmark.cells import Cell, cell_experiment, method_names, parse_method
from ind_sb3.benchmark.runner import print_boards, run_cells
from ind_sb3.cli import INTERRUPTED, ArgumentParser, command
from ind_sb3.config import ConfigError, evaluation_seeds, load_yaml
from ind_sb3.distributed import ray_cluster
from ind_sb3.envs.scenarios import action_space_kind
from ind_sb3.evaluation.heldout import CURVE_EVAL_SEED, DEFAULT_CURVE_EPISODES
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES
from ind_sb3.evaluation.policies import applicable_baselines, check_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.algorithms import algorithms_for, independent_methods, shared_methods
from ind_sb3.learners.training import check_buildable


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.benchmark",
        description=__doc__,
    )
    _add_matrix_options(parser)
    _add_evaluation_options(parser)
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel worker processes (default: number of cores)",
    )
    _add_output_options(parser)
    _add_ray_options(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _add_matrix_options(parser: argparse.ArgumentParser) -> None:
    """The cells: experiments, methods, seeds, the learners' budget."""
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


def _add_evaluation_options(parser: argparse.ArgumentParser) -> None:
    """The final evaluation and the learners' held-out curve."""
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


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    """Where the run folders and the rows go."""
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


def _add_ray_options(parser: argparse.ArgumentParser) -> None:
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


def _check_options(args: argparse.Namespace) -> None:
    """The one-line refusals of the numbers and the seeds of the command line."""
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


def plan(args: argparse.Namespace) -> list[Cell]:
    """Validate the command line into the list of cells."""
    _check_options(args)
    if args.algos is not None:
        args.algos = list(dict.fromkeys(args.algos))  # a method named twice is one set of cells
        for method in args.algos:
            parse_method(method)
    args.seeds = list(dict.fromkeys(args.seeds))
    cells = []
    for config_path in args.config:
        base = load_experiment(base={**load_yaml(config_path), "episodes": 1, "timesteps": None})
        methods = args.algos if args.algos is not None else _default_methods(base.env_id, base.env)
        for method in methods:
            cells += _method_cells(args, str(config_path), str(base.name), method, base.env_id, base.env)
    return cells


def _default_methods(env_id: str, env: dict) -> list[str]:
    """Every learner that takes the experiment's actions, every baseline that applies to its scenario."""
    fitting = algorithms_for(action_space_kind(env))
    return [
        *(m for m, algo in independent_methods().items() if algo in fitting),
        *(m for m, algo in shared_methods().items() if algo in fitting),
        *applicable_baselines(env_id, env),
    ]


def _method_cells(
    args: argparse.Namespace, config_path: str, name: str, method: str, env_id: str, env: dict
) -> list[Cell]:
    """One method's cells of one experiment, one per seed, each cell's config valid before anything runs."""
    kind, _ = parse_method(method)
    if kind == "baseline":
        try:
            check_baseline(method, env_id, env)
        except ConfigError as exc:
            raise ConfigError(f"{config_path}, method {method}: {exc}") from None
    cells = []
    for seed in args.seeds:
        cell = Cell(
            config_path,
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


@command(errors=(ValueError,))
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    leaderboards = Path(args.leaderboards)
    cells = plan(args)
    boards = {cell: board_path(cell, leaderboards, args.leaderboard) for cell in cells}
    done = finished_cells(cells, leaderboards, args.leaderboard)
    todo = [c for c in cells if c not in done]
    first_cell: dict[Path, Cell] = {}
    for cell, board in boards.items():
        first_cell.setdefault(board, cell)
    for board, cell in first_cell.items():
        print(f"rows go to {board} ({board_reason(cell, args.leaderboard is not None)})", file=sys.stderr)
    where = f"in {args.workers} worker process" + ("es" if args.workers != 1 else "")
    connected = args.ray is not None and bool(todo)
    if connected:
        address = ray_cluster.connect(args.ray)
        where = f"as tasks on the Ray cluster at {address} ({ray_cluster.cluster_cpus()} CPUs)"
        if args.shared_fs:
            args.out = str(Path(args.out).resolve())  # the tasks do not run in this folder
    print(f"{len(cells)} cells, {len(done)} already on the leaderboard, {len(todo)} to run {where}", file=sys.stderr)
    try:
        failures = run_cells(todo, args)
    except KeyboardInterrupt:
        # Rows are appended whole, one per finished cell; the cells still running were cancelled.
        print(
            "interrupted: the finished cells are on the board; the same command resumes the others "
            "(a learner cell from its last checkpoint)",
            file=sys.stderr,
        )
        return INTERRUPTED
    finally:
        if connected:
            ray_cluster.disconnect()
    print_boards(list(first_cell))
    return 1 if failures else 0
