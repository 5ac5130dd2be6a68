"""``python -m ind_sb3.benchmark``: (experiment x method x seed) train-and-evaluate jobs feeding leaderboards.

Example::

    python -m ind_sb3.benchmark --config experiments/paper.yaml \\
        --algos idqn ippo ps-dqn ps-ppo random idle slower idm --seeds 0 1 2 --workers 2

Methods: ``idqn`` / ``ippo`` (independent learners, one SB3 model per agent), any per-agent list such as
``dqn,ppo,dqn``, ``ps-dqn`` / ``ps-ppo`` (one model shared by all agents, through SuperSuit), and the baselines
``random``, ``idle``, ``slower``, ``idm`` (evaluated only). Learners train on the experiment's budget (or
``--episodes`` / ``--timesteps``) and are evaluated on held-out seeds like the baselines.

Each finished cell appends one row to ``<leaderboards>/<experiment>.csv``; a rerun skips the cells whose row is
already there (same experiment, method, seed, evaluation episodes and config hash), so an interrupted benchmark
resumes where it stopped.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import datetime
import multiprocessing
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ind_sb3.cli import ArgumentParser
from ind_sb3.config import ConfigError, ExperimentConfig, closest, load_experiment, load_yaml
from ind_sb3.evaluate import BASELINES, DEFAULT_EVAL_EPISODES, METRICS

LEARNERS = {"idqn": "dqn", "ippo": "ppo"}
SHARED = {"ps-dqn": "dqn", "ps-ppo": "ppo"}


def method_names() -> list[str]:
    return [*LEARNERS, *SHARED, *BASELINES]


@dataclasses.dataclass(frozen=True)
class Cell:
    """One job: a method on an experiment with a seed."""

    config_path: str
    experiment: str
    method: str
    seed: int
    episodes: int | None
    timesteps: int | None
    eval_episodes: int

    @property
    def label(self) -> str:
        return f"{self.experiment}/{self.method}/s{self.seed}"


def parse_method(method: str) -> tuple[str, list[str] | str]:
    """``(kind, algos)``: kind is learner, shared or baseline."""
    from ind_sb3.agents import ALGORITHMS

    if method in LEARNERS:
        return "learner", LEARNERS[method]
    if method in SHARED:
        return "shared", SHARED[method]
    if method in BASELINES:
        return "baseline", method
    parts = method.split(",")
    if len(parts) > 1 and all(p in ALGORITHMS for p in parts):
        return "learner", parts
    raise ConfigError(
        f"unknown method {method!r}{closest(method, method_names())}; accepted: "
        + ", ".join(method_names())
        + ", or a per-agent list such as dqn,ppo,dqn"
    )


def cell_experiment(cell: Cell) -> ExperimentConfig:
    """The validated experiment of a cell: the YAML, with the cell's method, seed and budget."""
    from ind_sb3.run import resolve_hyperparams

    data: dict[str, Any] = load_yaml(cell.config_path)
    data.pop("agents", None)
    kind, algos = parse_method(cell.method)
    if kind != "baseline":
        data["algo"] = algos
    data["seed"] = cell.seed
    if cell.episodes is not None:
        data["episodes"], data["timesteps"] = cell.episodes, None
    if cell.timesteps is not None:
        data["timesteps"], data["episodes"] = cell.timesteps, None
    if data.get("episodes") is None and data.get("timesteps") is None:
        data["episodes"] = 1  # baselines do not train; a budget keeps the config valid
    exp = load_experiment(base=data)
    resolve_hyperparams(exp)
    return exp


def cell_algo_name(cell: Cell, exp: ExperimentConfig) -> str:
    kind, _algos = parse_method(cell.method)
    name = cell.method.replace(",", "-")
    return f"{name}-{exp.tag}" if exp.tag and kind != "baseline" else name


def cell_hash(cell: Cell, exp: ExperimentConfig) -> str:
    """What makes two cells the same job: env, and for learners the budget and hyperparameters too."""
    from ind_sb3.run_folder import config_hash

    kind, _ = parse_method(cell.method)
    if kind == "baseline":
        return config_hash({"env_id": exp.env_id, "env": exp.env})
    return config_hash({**exp.to_dict(), "method": cell.method})


def _versions() -> str:
    from ind_sb3.run_folder import package_versions

    return ";".join(f"{k}={v}" for k, v in package_versions().items())


def run_cell(cell: Cell, out: str, leaderboards: str) -> dict[str, Any]:
    """Train (learners) and evaluate one cell, then append its leaderboard row. Runs in a worker process."""
    import torch

    from ind_sb3.evaluate import evaluate_baseline, evaluate_run_dir, write_evaluation
    from ind_sb3.leaderboard import append_row
    from ind_sb3.run_folder import RunFolder, git_commit

    torch.set_num_threads(1)  # one core per worker: the networks are small, the workers many
    start = time.perf_counter()
    exp = cell_experiment(cell)
    kind, _ = parse_method(cell.method)
    algo_name = cell_algo_name(cell, exp)
    folder = RunFolder(Path(out) / exp.name, RunFolder.stem(exp.name, [algo_name], cell.seed))
    train_episodes = train_steps = 0
    steps_per_s: float | None = None
    if kind == "baseline":
        result, summary = evaluate_baseline(cell.method, exp, episodes=cell.eval_episodes, seed=cell.seed)
        write_evaluation(
            folder.path,
            result,
            summary,
            {"policy": cell.method, "eval_seed": cell.seed, "episodes": cell.eval_episodes},
        )
    else:
        from ind_sb3.training import TrainResult

        train_start = time.perf_counter()
        trained: TrainResult = _train_into(folder, exp, kind, cell)
        train_time = time.perf_counter() - train_start
        train_episodes, train_steps = trained.progress.episodes, trained.progress.env_steps
        steps_per_s = round(train_steps / train_time, 2) if train_time > 0 else None
        result, summary = evaluate_run_dir(folder.path, episodes=cell.eval_episodes, seed=cell.seed)
    joint = summary["joint"]
    row = {
        "experiment": exp.name,
        "algo": algo_name,
        "seed": cell.seed,
        "train_episodes": train_episodes,
        "train_timesteps": train_steps,
        "eval_episodes": cell.eval_episodes,
        **{k: round(float(joint[k]), 6) for k in (*METRICS, "score_std")},
        "wall_time_s": round(time.perf_counter() - start, 2),
        "steps_per_s": steps_per_s,
        "versions": _versions(),
        "git_commit": git_commit(),
        "config_hash": cell_hash(cell, exp),
        "run_dir": str(folder.path),
        "finished_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    append_row(Path(leaderboards) / f"{exp.name}.csv", row)
    return row


def _train_into(folder: Any, exp: ExperimentConfig, kind: str, cell: Cell) -> Any:
    """Train a learner into its run folder exactly as the ``python -m ind_sb3.run`` command it records."""
    from ind_sb3.training import train_into

    shared = kind == "shared"
    budget = ["--episodes", str(exp.episodes)] if exp.episodes is not None else ["--timesteps", str(exp.timesteps)]
    argv = ["--config", cell.config_path, "--algo", exp.algo[0] if shared else ",".join(exp.algo)]
    argv += ["--seed", str(exp.seed), *budget, *(["--shared"] if shared else [])]
    result, _ = train_into(folder, exp, argv, shared=shared)
    return result


def finished_cells(cells: Sequence[Cell], leaderboards: Path) -> set[Cell]:
    """The cells whose leaderboard row already exists (same experiment, algo, seed, eval episodes, hash)."""
    import pandas as pd

    from ind_sb3.leaderboard import read_leaderboard

    done: set[Cell] = set()
    tables: dict[str, pd.DataFrame] = {}
    for cell in cells:
        path = leaderboards / f"{cell.experiment}.csv"
        if not path.exists():
            continue
        if cell.experiment not in tables:
            tables[cell.experiment] = read_leaderboard(path)
        table = tables[cell.experiment]
        exp = cell_experiment(cell)
        match = table[
            (table["algo"] == cell_algo_name(cell, exp))
            & (table["seed"] == cell.seed)
            & (table["eval_episodes"] == cell.eval_episodes)
            & (table["config_hash"].astype(str) == cell_hash(cell, exp))
        ]
        if len(match):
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
        default=["idqn", "ippo", "ps-dqn", "ps-ppo", *BASELINES],
        help="methods (default: all): " + " ".join(method_names()),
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
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel worker processes (default: number of cores)",
    )
    parser.add_argument("--out", default="runs/benchmark", help="parent of the cells' run folders")
    parser.add_argument("--leaderboards", default="leaderboards", help="folder of the leaderboard CSVs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def plan(args: argparse.Namespace) -> list[Cell]:
    """Validate the command line into the list of cells."""
    for name, value, low in (
        ("--workers", args.workers, 1),
        ("--eval-episodes", args.eval_episodes, 1),
        ("--episodes", args.episodes, 1),
        ("--timesteps", args.timesteps, 1),
    ):
        if value is not None and value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value}")
    if any(seed < 0 for seed in args.seeds):
        raise ConfigError(f"--seeds must be integers >= 0, got {args.seeds}")
    for method in args.algos:
        parse_method(method)
    from ind_sb3.training import check_buildable

    cells = []
    for config_path in args.config:
        name = str(load_experiment(base={**load_yaml(config_path), "episodes": 1, "timesteps": None}).name)
        for method in args.algos:
            kind, _ = parse_method(method)
            for seed in args.seeds:
                cell = Cell(str(config_path), name, method, seed, args.episodes, args.timesteps, args.eval_episodes)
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
        done = finished_cells(cells, leaderboards)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    todo = [c for c in cells if c not in done]
    print(
        f"{len(cells)} cells, {len(done)} already on the leaderboard, {len(todo)} to run with {args.workers} workers",
        file=sys.stderr,
    )
    failures = _run_all(todo, args)
    _print_leaderboards(sorted({c.experiment for c in cells}), leaderboards)
    return 1 if failures else 0


def _run_all(todo: list[Cell], args: argparse.Namespace) -> int:
    from tqdm import tqdm

    failures = 0
    bar = tqdm(total=len(todo), unit="cell", disable=args.no_progress, file=sys.stderr, dynamic_ncols=True)
    context = multiprocessing.get_context("spawn")  # no forked torch/pygame state in the workers
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
        futures = {pool.submit(run_cell, cell, args.out, args.leaderboards): cell for cell in todo}
        try:
            for future in concurrent.futures.as_completed(futures):
                cell = futures[future]
                try:
                    row = future.result()
                    bar.set_postfix_str(f"{cell.label}: score {row['score']:.2f}, crash {row['crash_rate']:.0%}")
                except Exception as exc:
                    failures += 1
                    tqdm.write(f"cell {cell.label} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
                bar.update(1)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    bar.close()
    return failures


def _print_leaderboards(experiments: list[str], leaderboards: Path) -> None:
    from ind_sb3.leaderboard import read_leaderboard, summarize, to_markdown

    for name in experiments:
        path = leaderboards / f"{name}.csv"
        if path.exists():
            print(f"\n## {name} ({path})\n")
            print(to_markdown(summarize(read_leaderboard(path))))


if __name__ == "__main__":
    raise SystemExit(main())
