"""``python -m ind_sb3.tune``: Optuna tuning of the independent learners (idqn / ippo) on an experiment.

Examples::

    python -m ind_sb3.tune --algo dqn --trials 40 --episodes 200              # embedded journal file
    python -m ind_sb3.tune --algo ppo --trials 40 --episodes 200 --workers 2  # two processes, one study
    python -m ind_sb3.tune --algo dqn --trials 100 --episodes 200 \\
        --storage postgresql://postgres@db-host:5432/optuna                 # same command on every machine
    python -m ind_sb3.tune --algo dqn --episodes 200 --report                 # redraw the study's outputs
    python -m ind_sb3.run --config tuning/studies/paper-dqn/best.yaml         # train with the best trial

A trial trains one SB3 model per agent (every agent uses ``--algo``; one hyperparameter set shared by all
agents, or one set per agent with ``--per-agent``) on the experiment for the per-trial budget, evaluates the
models ``--evals`` times during training on held-out scenes (the same scenes for every trial), reports each
joint score to the pruner, and returns the last evaluation's joint score. Diverged trials (NaN losses, scores
or weights) are pruned, not crashed. A budget too short for any model to take a gradient step (below every
``learning_starts`` the space samples) is announced by a warning line before the trials run.

``--trials`` is the study's total of finished (complete or pruned) trials, counted over every worker and every
run: rerunning the same command resumes the study and only runs what is missing. A study remembers its
settings (experiment, budget, evaluations, seeds): the same ``--study`` with other settings is refused, with
the flags that resume it and a ``--study`` name for a new one.

Outputs, written when the workers are done (or with ``--report`` alone), in the study's folder ``<out>``
(default ``tuning/studies/<study>/``, git-ignored): ``trials.csv``, ``history.png``, ``importance.png``, and the
best trial as an experiment YAML, ``best.yaml``, for ``python -m ind_sb3.run --config`` and ``python -m
ind_sb3.benchmark --config ... --algos idqn``. ``--export PATH`` writes it elsewhere (e.g. a committed
``experiments/tuned/`` file). The export records the study and trial it came from; an existing export of
another study is never replaced unless ``--export`` names the file or ``--force`` is given (the command
refuses before any trial runs).
"""

# The thin entry point (argv -> TuneSettings -> workers -> report); the tuning itself is ind_sb3.tuning's.
from __future__ import annotations

import argparse
import dataclasses
import re
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna

from ind_sb3.cli import INTERRUPTED, ArgumentParser, command
from ind_sb3.config import ConfigError, ExperimentConfig, closest, evaluation_seeds, load_yaml, with_run_settings
from ind_sb3.experiment import build_experiment
from ind_sb3.learners.algorithms import ALGORITHMS, refuse_unfit
from ind_sb3.learners.training import check_buildable
from ind_sb3.tuning.report import check_export_target, export_best, print_summary, write_report
from ind_sb3.tuning.settings import PRUNERS, TUNING_EVAL_SEED, TUNING_TRAIN_SEED, TuneSettings, per_trial_budget
from ind_sb3.tuning.storage import check_copy_target, copy_to_journal, open_storage, shown_url, storage_kind
from ind_sb3.tuning.study import budget_used, budget_warning, create_or_load_study, release_dead_trials
from ind_sb3.tuning.workers import run_ray_workers, run_workers


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.tune",
        description=__doc__,
    )
    _add_study_options(parser)
    _add_trial_options(parser)
    _add_output_options(parser)
    return parser


def _add_study_options(parser: argparse.ArgumentParser) -> None:
    """What is tuned, the study, its storage and its workers."""
    parser.add_argument(
        "--algo",
        required=True,
        help=f"one of {', '.join(ALGORITHMS)} (dqn tunes idqn, ...); every agent uses it",
    )
    parser.add_argument(
        "--config", default="experiments/paper.yaml", help="experiment YAML (default: experiments/paper.yaml)"
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=20,
        help="finished (complete + pruned) trials of the study, over all workers and runs (default 20)",
    )
    parser.add_argument("--study", help="study name (default: <experiment>-<algo>, plus -per-agent)")
    parser.add_argument(
        "--storage",
        help="sqlite:///FILE.db, postgresql://USER@HOST:PORT/DB, or a journal file *.log "
        "(default: tuning/studies/<study>.log, an embedded journal file)",
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes on this machine (default 1)")
    parser.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="run the --workers workers as tasks on a Ray cluster (host:port, 'auto', or without a value "
        "RAY_ADDRESS) sharing the one study: use a --storage every machine reaches (PostgreSQL)",
    )
    parser.add_argument("--timeout", type=float, help="seconds after which workers start no new trial")


def _add_trial_options(parser: argparse.ArgumentParser) -> None:
    """One trial: its budget, evaluations, pruner, sampler and seed."""
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, help="per-trial budget in shared episodes (default: the YAML's)")
    budget.add_argument("--timesteps", type=int, help="per-trial budget per model in timesteps")
    parser.add_argument("--eval-episodes", type=int, default=20, help="episodes per evaluation (default 20)")
    parser.add_argument(
        "--evals",
        type=int,
        default=4,
        help="evaluations per trial, the last one at the end of training, the others for pruning (default 4)",
    )
    parser.add_argument(
        "--eval-seed",
        type=int,
        default=TUNING_EVAL_SEED,
        help=f"evaluation seed (default {TUNING_EVAL_SEED}: scenes the benchmark does not evaluate on)",
    )
    parser.add_argument("--pruner", default="median", help="median (default), halving, hyperband or none")
    parser.add_argument("--startup-trials", type=int, default=5, help="median pruner: trials never pruned (default 5)")
    parser.add_argument(
        "--sampler-seed",
        type=int,
        help="seed of the TPE sampler (worker i uses seed + i; on several machines give each its own)",
    )
    parser.add_argument(
        "--per-agent",
        action="store_true",
        help="sample one hyperparameter set per agent instead of one shared by all",
    )
    parser.add_argument(
        "--seed",
        type=int,
        help=f"training seed of every trial (default: {TUNING_TRAIN_SEED}, a seed no board cell trains with)",
    )


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    """The report, the export of the best trial, RDB heartbeats, and the journal copy."""
    parser.add_argument("--out", help="folder of trials.csv and the plots (default: tuning/studies/<study>/)")
    parser.add_argument(
        "--export",
        metavar="PATH",
        help="experiment YAML of the best trial (default: <out>/best.yaml, the study's own file, git-ignored "
        "under tuning/studies/); a file named here is replaced, e.g. --export experiments/tuned/paper_dqn.yaml",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace the default export file even if it holds another study's export",
    )
    parser.add_argument(
        "--heartbeat",
        type=int,
        default=10,
        help="RDB storages: seconds between heartbeats of a running trial (default 10)",
    )
    parser.add_argument(
        "--grace-period",
        type=int,
        help="RDB storages: a running trial without heartbeat for this long is failed and retried "
        "(default: 3 heartbeats)",
    )
    parser.add_argument("--max-retry", type=int, default=3, help="retries of a failed (killed) trial (default 3)")
    parser.add_argument("--report", action="store_true", help="only write the outputs of the stored study")
    parser.add_argument(
        "--copy-to",
        metavar="FILE.log",
        help="also copy the study to this journal file at the end (e.g. a PostgreSQL study into "
        "tuning/results/<study>/study.log, which a clone reads with --storage FILE.log --report); an earlier "
        "copy of the same study is replaced, a file holding another study is refused",
    )


def _check_min(name: str, value: float | None, low: float) -> None:
    if value is not None and value < low:
        kind = "a number" if isinstance(value, float) else "an integer"
        raise ConfigError(f"{name} must be {kind} >= {low:g}, got {value:g}")


def _checked_numbers(args: argparse.Namespace) -> int:
    """The one-line refusals of the numbers of the command line; returns the grace period of RDB heartbeats."""
    for name, value, low in (
        ("--trials", args.trials, 1),
        ("--workers", args.workers, 1),
        ("--episodes", args.episodes, 1),
        ("--timesteps", args.timesteps, 1),
        ("--eval-episodes", args.eval_episodes, 1),
        ("--evals", args.evals, 1),
        ("--eval-seed", args.eval_seed, 0),
        ("--startup-trials", args.startup_trials, 0),
        ("--sampler-seed", args.sampler_seed, 0),
        ("--seed", args.seed, 0),
        ("--heartbeat", args.heartbeat, 1),
        ("--max-retry", args.max_retry, 0),
    ):
        _check_min(name, value, low)
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(f"--timeout must be a number of seconds > 0, got {args.timeout:g}")
    grace_period = args.grace_period if args.grace_period is not None else 3 * args.heartbeat
    if grace_period <= args.heartbeat:
        raise ConfigError(
            f"--grace-period must be longer than --heartbeat ({args.heartbeat} s), got {grace_period}"
            " (a live trial would be failed between two heartbeats)"
        )
    return grace_period


def _experiment(args: argparse.Namespace, algo: str) -> tuple[dict[str, Any], ExperimentConfig]:
    """The experiment a trial trains (the YAML with the tuning's budget and seed, validated) and its raw data;
    refused here if a trial's models cannot be built or its evaluations do not fit its budget."""
    data = with_run_settings(
        load_yaml(args.config),
        algo=algo,
        seed=TUNING_TRAIN_SEED if args.seed is None else args.seed,
        episodes=args.episodes,
        timesteps=args.timesteps,
    )
    exp = build_experiment(data)
    if not args.report:
        # A trial builds ind_sb3's defaults with the sampled values (validated as sampled), never the YAML's own
        # hyperparams, extractor or per_agent: check that the env builds and that those models fit its observation.
        check_buildable(dataclasses.replace(exp, hyperparams={}, extractor={}, per_agent={}))
    if args.evals > per_trial_budget(exp):
        raise ConfigError(
            f"--evals ({args.evals}) exceeds the per-trial budget ({per_trial_budget(exp)}); "
            "give fewer evaluations or a larger --episodes / --timesteps"
        )
    evaluation_seeds(args.eval_seed, args.eval_episodes)  # rejects more episodes than a seed's block holds
    return data, exp


def settings_from_args(args: argparse.Namespace, argv: Sequence[str]) -> TuneSettings:
    """Validate the command line into :class:`TuneSettings`.

    :raises ConfigError: on any bad value, an unreadable or invalid experiment, an unsupported storage
    """
    algo = args.algo.strip().lower()
    if algo not in ALGORITHMS:
        refuse_unfit(algo)
        raise ConfigError(
            f"unknown algorithm {args.algo!r}{closest(algo, ALGORITHMS)}; accepted: " + ", ".join(ALGORITHMS)
        )
    if args.pruner not in PRUNERS:
        raise ConfigError(
            f"unknown pruner {args.pruner!r}{closest(args.pruner, PRUNERS)}; accepted: " + ", ".join(PRUNERS)
        )
    grace_period = _checked_numbers(args)
    data, exp = _experiment(args, algo)

    study = args.study or f"{exp.name}-{algo}" + ("-per-agent" if args.per_agent else "")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", study):
        raise ConfigError(f"study name {study!r} must be letters, digits, '.', '_' or '-' (it names files)")
    storage = args.storage or str(Path("tuning") / "studies" / f"{study}.log")
    storage_kind(storage)
    out = args.out or str(Path("tuning") / "studies" / study)
    return TuneSettings(
        algo=algo,
        config=str(args.config),
        experiment=data,
        study=study,
        storage=storage,
        trials=args.trials,
        workers=args.workers,
        timeout=args.timeout,
        eval_episodes=args.eval_episodes,
        evals=args.evals,
        eval_seed=args.eval_seed,
        pruner=args.pruner,
        startup_trials=args.startup_trials,
        sampler_seed=args.sampler_seed,
        per_agent=args.per_agent,
        out=out,
        export=args.export or str(Path(out) / "best.yaml"),
        replace_export=args.force or args.export is not None,
        heartbeat=args.heartbeat,
        grace_period=grace_period,
        max_retry=args.max_retry,
        command=shlex.join(["python", "-m", "ind_sb3.tune", *argv]),
    )


# Ctrl-C before the workers started (opening the storage), or while writing the report.
@command(interrupted="interrupted")
def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    settings = settings_from_args(args, argv)
    storage, study = _open_study(args, settings)
    failed_workers, interrupted = 0, False
    if not args.report:
        failed_workers, interrupted = _run_trials(args, settings, study)
        study = optuna.load_study(study_name=settings.study, storage=storage)
    exported = _write_outputs(args, settings, study, storage)
    if exported is None:
        print("no completed trial yet: nothing exported")
    if failed_workers:
        print(f"error: {failed_workers} worker process(es) failed (see their messages above)", file=sys.stderr)
        return 1
    return INTERRUPTED if interrupted else 0


def _open_study(args: argparse.Namespace, settings: TuneSettings) -> tuple[Any, optuna.Study]:
    """The storage and the study (created or resumed; with ``--report``, only loaded), after every check that can
    refuse the command before a trial runs."""
    if args.copy_to:  # before the study is opened: a refused copy leaves no trace in the storage
        check_copy_target(settings.study, settings.storage, Path(args.copy_to))
    if args.report and storage_kind(settings.storage) == "journal" and not Path(settings.storage).exists():
        raise ConfigError(f"no study {settings.study!r}: journal file {settings.storage!r} does not exist")
    storage = open_storage(settings)
    if args.report:
        try:
            study = optuna.load_study(study_name=settings.study, storage=storage)
        except KeyError:
            raise ConfigError(f"no study {settings.study!r} in {shown_url(settings.storage)}") from None
    else:
        study = create_or_load_study(settings, storage)
    check_export_target(study, settings)  # before any trial runs, not after hours of tuning
    return storage, study


def _run_trials(args: argparse.Namespace, settings: TuneSettings, study: optuna.Study) -> tuple[int, bool]:
    """Run the study's missing trials on the workers: the number of workers that failed, and whether Ctrl-C
    stopped them (the report is written all the same)."""
    for number in release_dead_trials(study, settings):
        print(f"trial {number}: its worker died; failed and re-enqueued", file=sys.stderr)
    used = budget_used(study)
    print(
        f"study {settings.study!r} on {shown_url(settings.storage)}: {used} of {settings.trials} trials "
        f"finished or running; {settings.workers} worker(s), {settings.algo} for every agent"
        + (", one set per agent" if settings.per_agent else ""),
        file=sys.stderr,
    )
    if used >= settings.trials:
        return 0, False
    warning = budget_warning(settings)
    if warning is not None:  # before hours of trials that cannot differ
        print(warning, file=sys.stderr)
    try:
        if args.ray is not None:
            return run_ray_workers(settings, len(study.trials), settings.trials - used, args.ray), False
        return run_workers(settings, existing=len(study.trials), remaining=settings.trials - used), False
    except KeyboardInterrupt:
        return 0, True


def _write_outputs(args: argparse.Namespace, settings: TuneSettings, study: optuna.Study, storage: Any) -> Path | None:
    """The report, the journal copy and the export of the best trial; prints the summary and the files."""
    written = write_report(study, Path(settings.out))
    if args.copy_to:
        written.append(copy_to_journal(settings.study, storage, settings.storage, Path(args.copy_to)))
    exported = export_best(study, settings)  # refused if another study's export appeared while the trials ran
    print_summary(study, settings, budget=None if args.report else settings.trials)
    print("wrote:")
    for path in [*written, *([exported] if exported else [])]:
        print(f"  {path}")
    return exported


if __name__ == "__main__":
    raise SystemExit(main())
