"""``python -m ind_sb3.run``: train one SB3 model per controlled vehicle and write a run folder.

Examples::

    python -m ind_sb3.run                                   # built-in default, about 2 minutes on 2 cores
    python -m ind_sb3.run --config experiments/paper.yaml --algo dqn,ppo,dqn --episodes 20
    python -m ind_sb3.run --config experiments/paper.yaml --set env.vehicles_density=2 --set dqn.gamma=0.9
    python -m ind_sb3.run --resume runs/default__dqn__s0__20261215-101500   # continue a killed run
    python -m ind_sb3.run --episodes 500 --eval-every 50    # held-out learning curve in evaluations.csv

A run writes a checkpoint about every 10% of its budget (``--checkpoint-every``); ``--resume RUN_DIR``
continues an unfinished run from its latest one, in the same folder, to its configured budget.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from tqdm import tqdm

from ind_sb3.cli import INTERRUPTED, ArgumentParser, command
from ind_sb3.config import (
    DEFAULT_EXPERIMENT,
    ConfigError,
    ExperimentConfig,
    evaluation_seeds,
    load_yaml,
    with_run_settings,
)
from ind_sb3.evaluation.heldout import DEFAULT_CURVE_EPISODES, CurveSettings
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import resolve_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.learners.checkpoint import latest_checkpoint, read_run_record
from ind_sb3.learners.coordinator import Progress, TrainResult
from ind_sb3.learners.training import check_buildable, check_resumable, train_into
from ind_sb3.results.metrics import EpisodeRecord
from ind_sb3.results.run_folder import RunFolder, run_command
from ind_sb3.results.run_paths import RunPaths


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.run",
        description=__doc__,
    )
    parser.add_argument("--config", help="experiment YAML (default: the built-in default experiment)")
    parser.add_argument(
        "--algo",
        help=f"one of {', '.join(ALGORITHMS)}, or a comma list with one per agent (e.g. dqn,ppo,dqn)",
    )
    parser.add_argument("--agents", type=int, help="number of controlled vehicles (agents)")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, help="training budget in shared episodes")
    budget.add_argument("--timesteps", type=int, help="training budget per model, as SB3's learn(total_timesteps)")
    parser.add_argument("--seed", type=int, help="run seed (agent i's model uses seed + i)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override: env.<key>=..., <algo>.<hyperparameter>=..., extractor.<key>=... (repeatable, applied last)",
    )
    parser.add_argument("--out", default="runs", help="parent folder of the run folder (default: runs)")
    parser.add_argument(
        "--stock-observation",
        action="store_true",
        help="use highway-env's own (slower, identical) Kinematics observation",
    )
    parser.add_argument(
        "--shared",
        action="store_true",
        help="parameter sharing: one model for all agents, trained through SuperSuit (a baseline)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        metavar="K",
        help="write a checkpoint every K shared episodes (default: about every 10%% of the budget; 0: none)",
    )
    parser.add_argument(
        "--eval-every",
        type=int,
        metavar="K",
        help="held-out learning curve: evaluate the current policies every K shared episodes (and at 0 and at the "
        "end) on fixed held-out scenes, rows to RUN_DIR/evaluations.csv (default: 0, none; with --resume: the run's)",
    )
    parser.add_argument(
        "--curve-episodes",
        type=int,
        metavar="N",
        help=f"held-out scenes per curve point (default: {DEFAULT_CURVE_EPISODES}; with --resume: the run's)",
    )
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue an unfinished run folder from its latest checkpoint to its configured budget",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


#: Flags that define the experiment: a resumed run continues its own, recorded one.
_EXPERIMENT_FLAGS = ("config", "algo", "agents", "episodes", "timesteps", "seed", "overrides", "shared")


def _resume_target(args: argparse.Namespace) -> tuple[ExperimentConfig, bool]:
    """The experiment of the run folder to resume, and whether it is a parameter-sharing run."""
    given = [name for name in _EXPERIMENT_FLAGS if getattr(args, name) not in (None, [], False)]
    if given:
        flags = ", ".join("--" + ("set" if n == "overrides" else n.replace("_", "-")) for n in given)
        raise ConfigError(f"--resume continues the run's recorded experiment: drop {flags}")
    config, shared = check_resumable(args.resume)
    data = {k: v for k, v in config.items() if k not in ("agents", "shared")}
    exp = load_experiment(None, [], base=data)
    if shared:
        exp.algo = exp.algo[:1] * exp.n_agents
    return exp, shared


def _curve_settings(args: argparse.Namespace) -> tuple[int, int]:
    """``--eval-every`` and ``--curve-episodes``, validated; a resumed run continues with its recorded ones."""
    recorded = (read_run_record(args.resume) or {}) if args.resume is not None else {}
    eval_every = args.eval_every if args.eval_every is not None else int(recorded.get("eval_every") or 0)
    episodes = args.curve_episodes if args.curve_episodes is not None else recorded.get("curve_episodes")
    curve_episodes = int(episodes) if episodes is not None else DEFAULT_CURVE_EPISODES
    if eval_every < 0:
        raise ConfigError(f"--eval-every must be an integer >= 0 (0: no held-out curve), got {eval_every}")
    if curve_episodes < 1:
        raise ConfigError(f"--curve-episodes must be an integer >= 1, got {curve_episodes}")
    evaluation_seeds(0, curve_episodes)  # rejects more scenes than an evaluation seed's block holds
    return eval_every, curve_episodes


def experiment_from_args(args: argparse.Namespace) -> ExperimentConfig:
    """Combine the YAML (or built-in default), the flags and the ``--set`` overrides, then validate."""
    data = with_run_settings(
        load_yaml(args.config) if args.config else DEFAULT_EXPERIMENT,
        algo=args.algo,
        seed=args.seed,
        episodes=args.episodes,
        timesteps=args.timesteps,
        agents=args.agents,
    )
    if args.overrides:
        data.pop("agents", None)  # derived: recomputed from the overridden keys
    return load_experiment(None, args.overrides, base=data)


def _rate(values: pd.Series) -> str:
    return f"{100 * values.mean():.0f}%"


def summary_table(records: list[EpisodeRecord], steps: dict[str, int]) -> str:
    """Plain-text table per agent: score and crash share early vs late in training (first / last 10% of the
    episodes), spawn crashes, speed."""
    if not records:
        return "no episode finished"
    df = pd.DataFrame([r.__dict__ for r in records])
    episodes = sorted(df["episode"].unique())
    tail = max(1, len(episodes) // 10)
    early = df[df["episode"].isin(episodes[:tail])]
    late = df[df["episode"].isin(episodes[-tail:])]
    lines = [
        f"{'agent':<9} {'algo':<5} {'steps':>7} {'score first ' + str(tail):>15} {'score last ' + str(tail):>14} "
        f"{'crash first':>11} {'crash last':>10} {'spawn':>6} {'speed':>6}"
    ]
    rows = [(str(agent), group) for agent, group in df.groupby("agent", sort=True)] + [("all", df)]
    for name, group in rows:
        first, last = early[early.index.isin(group.index)], late[late.index.isin(group.index)]
        if name == "all":  # the joint score: the mean over agents of each shared episode
            algo, agent_steps = "", sum(steps.values())
            first_score = first.groupby("episode")["score"].mean().mean()
            last_score = last.groupby("episode")["score"].mean().mean()
        else:
            algo, agent_steps = group["algo"].iloc[0], steps.get(name, 0)
            first_score, last_score = first["score"].mean(), last["score"].mean()
        lines.append(
            f"{name:<9} {algo:<5} {agent_steps:>7} {first_score:>15.2f} {last_score:>14.2f} "
            f"{_rate(first['crashed']):>11} {_rate(last['crashed']):>10} {_rate(group['spawn_crash']):>6} "
            f"{group['mean_speed'].mean():>6.1f}"
        )
    return "\n".join(lines)


#: Shared episodes over which the progress bar averages score and crash rate.
PROGRESS_WINDOW = 20


class _ProgressBar:
    """tqdm bar over the budget showing episode, mean score and crash rate of the last
    :data:`PROGRESS_WINDOW` shared episodes, and steps/s."""

    def __init__(self, exp: ExperimentConfig, enabled: bool) -> None:
        self.exp = exp
        total = exp.episodes if exp.episodes is not None else exp.timesteps
        unit = "ep" if exp.episodes is not None else "step"
        self.bar = tqdm(total=total, unit=unit, disable=not enabled, dynamic_ncols=True, file=sys.stderr)
        self.recent: list[list[EpisodeRecord]] = []

    def resumed(self, earlier: list[EpisodeRecord]) -> None:
        """Fill the window with the episodes a resumed run kept, so its averages continue where they were."""
        by_episode: dict[int, list[EpisodeRecord]] = {}
        for record in earlier:
            by_episode.setdefault(record.episode, []).append(record)
        self.recent = [by_episode[episode] for episode in sorted(by_episode)][-PROGRESS_WINDOW:]
        if self.exp.episodes is not None:
            self.bar.n = min(len(by_episode), self.bar.total)

    def __call__(self, records: list[EpisodeRecord], progress: Progress) -> None:
        self.recent = [*self.recent[-(PROGRESS_WINDOW - 1) :], records]
        flat = [r for episode in self.recent for r in episode]
        score = sum(r.score for r in flat) / len(flat)
        crash = sum(r.crashed for r in flat) / len(flat)
        spawn = sum(r.spawn_crash for r in flat) / len(flat)
        done = progress.episodes if self.exp.episodes is not None else min(progress.agent_steps.values())
        self.bar.n = min(done, self.bar.total)
        self.bar.set_postfix_str(
            f"episode {progress.episodes} | score({PROGRESS_WINDOW}) {score:.2f} | crash {100 * crash:.0f}% "
            f"(spawn {100 * spawn:.0f}%) | {progress.steps_per_second:.1f} steps/s"
        )

    def close(self) -> None:
        self.bar.close()


def run_folder_files(run_dir: Path, written: Sequence[Path]) -> list[Path]:
    """What a run folder holds at the end of a run, in the order a reader needs it: what reruns it, the episode
    rows, the models and summary, then the logs and the checkpoint a ``--resume`` continues from.

    :param written: the files written at the end of training (models, learning curve)
    """
    paths = RunPaths(run_dir)
    candidates = [
        paths.config,
        paths.command,
        paths.versions,
        paths.episodes,
        paths.evaluations,
        paths.summary,
        *written,
        paths.logs,
        latest_checkpoint(run_dir),
        paths.run_record,
    ]
    files: list[Path] = []
    for path in candidates:
        if path is not None and path.exists() and path not in files:
            files.append(path)
    return files


def _resume_message(run_dir: Any) -> str:
    checkpoint = latest_checkpoint(run_dir)
    if checkpoint is None:
        return "resuming: no checkpoint was written yet, so training restarts from episode 0"
    return f"resuming from {checkpoint} (the episodes after it are trained again)"


class _StopOnce:
    """The run's Ctrl-C handler: the first press stops training, later ones cannot cut the final save in half.

    The first press raises KeyboardInterrupt, as Python's default handler does (training catches it and keeps the
    models trained so far); later presses are ignored with one line until the models and summary are written
    (:meth:`ind_sb3.results.run_folder.RunFolder.write_results` skips the learning curve when a press arrives while it
    writes them). Installed for the duration of :func:`main` (in the main thread), then the previous handler is
    back.
    """

    def __init__(self) -> None:
        self.pressed = 0
        self._previous: Any = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.pressed += 1
        if self.pressed == 1:
            raise KeyboardInterrupt
        if self.pressed == 2:
            print("\nCtrl-C again: still saving the models and summary.yaml", file=sys.stderr, flush=True)

    def __enter__(self) -> _StopOnce:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def main(argv: Sequence[str] | None = None) -> int:
    with _StopOnce() as stop:
        code = _main(argv)
        return INTERRUPTED if code == 0 and stop.pressed else code


def _setting_up(args: argparse.Namespace) -> tuple[ExperimentConfig, bool, RunFolder, CurveSettings]:
    """The command line into the experiment, whether it is parameter sharing, its run folder and its curve: a
    setting that fails, fails here, before a run folder exists."""
    if args.checkpoint_every is not None and args.checkpoint_every < 0:
        raise ConfigError(
            f"--checkpoint-every must be an integer >= 0 (0: no checkpoints), got {args.checkpoint_every}"
        )
    curve = CurveSettings(*_curve_settings(args))
    if args.resume is not None:
        exp, shared = _resume_target(args)
        return exp, shared, RunFolder.reopen(args.resume), curve
    exp, shared = experiment_from_args(args), args.shared
    if shared and len(set(exp.algo)) != 1:
        raise ConfigError(f"--shared trains one model for all agents: give one algorithm, got {','.join(exp.algo)}")
    # Builds the env and every model once: a setting they reject fails here, before a run folder exists.
    check_buildable(exp, shared=shared, fast_observation=not args.stock_observation)
    names = [ALGORITHMS[exp.algo[0]].shared_method] if shared else exp.algo
    return exp, shared, RunFolder(args.out, RunFolder.stem(exp.name, names, exp.seed)), curve


@command(interrupted="interrupted")  # Ctrl-C before training started, or while the results are printed
def _main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    exp, shared, folder, curve = _setting_up(args)
    # The networks are tiny: one intra-op thread is fastest (a second one made a gradient step in the main
    # thread, as in parameter-sharing training, several times slower here) and leaves the other core free.
    torch.set_num_threads(1)
    resolve_hyperparams(exp)
    budget = f"{exp.episodes} episodes" if exp.episodes is not None else f"{exp.timesteps} timesteps per model"
    learners = f"one shared {exp.algo[0]} model" if shared else ",".join(exp.algo)
    print(
        f"ind_sb3: {exp.name} | {exp.env_id} | {exp.n_agents} agents ({learners}) | {budget} | "
        f"seed {exp.seed}\nrun folder: {folder.path}",
        file=sys.stderr,
    )
    if args.resume is not None:
        print(_resume_message(folder.path), file=sys.stderr)
    bar = _ProgressBar(exp, enabled=not args.no_progress)
    start = time.perf_counter()
    try:
        result, written = train_into(
            folder,
            exp,
            run_command(argv),
            shared=shared,
            on_episode=bar,
            fast_observation=not args.stock_observation,
            checkpoint_every=args.checkpoint_every,
            resume=args.resume is not None,
            curve=curve,
            on_resume=bar.resumed,
        )
    finally:
        bar.close()
    _print_results(result, folder.path, written, time.perf_counter() - start)
    return INTERRUPTED if result.interrupted or folder.save_interrupted else 0


def _print_results(result: TrainResult, run_dir: Path, written: Sequence[Path], wall: float) -> None:
    """The per-agent table, the throughput and the files of the run folder."""
    steps = {agent: int(model.num_timesteps) for agent, model in result.models.items()}
    print(f"\n{summary_table(result.records, steps)}\n")
    print(
        f"{result.progress.episodes} episodes, {result.progress.env_steps} env steps in {wall:.1f} s "
        f"({result.progress.env_steps / max(wall, 1e-9):.1f} steps/s)"
        + (" -- interrupted, models saved as trained so far" if result.interrupted else "")
    )
    print("wrote:")
    for path in run_folder_files(run_dir, written):
        print(f"  {path}" + ("/" if path.is_dir() else ""))


if __name__ == "__main__":
    exit_code = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run is over: a late Ctrl-C cannot interrupt the exit
    raise SystemExit(exit_code)
