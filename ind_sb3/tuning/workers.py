"""Tuning workers: each runs ``study.optimize`` on the shared study until its budget of trials is used, in this
process, in spawned worker processes on this machine, or as Ray tasks on a cluster.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RetryHeartbeatStaleTrialCallback
from optuna.trial import FrozenTrial, TrialState

from ind_sb3.distributed import ray_cluster
from ind_sb3.tuning.objective import Objective, OverBudget
from ind_sb3.tuning.settings import BUDGET_STATES, TuneSettings, per_trial_budget
from ind_sb3.tuning.storage import open_storage, storage_kind
from ind_sb3.tuning.study import budget_used, evaluation_points, make_pruner, make_sampler

#: Seconds an interrupted command waits for its worker processes to leave on their own before terminating them.
_WORKER_EXIT_GRACE_S = 10.0


def _trial_printer(worker: int) -> Callable[[optuna.Study, FrozenTrial], None]:
    """The study callback that prints one line per finished trial of ``worker`` to stderr."""

    def print_trial(study: optuna.Study, trial: FrozenTrial) -> None:
        attrs = trial.user_attrs
        if attrs.get("over_budget"):
            return
        if trial.state == TrialState.COMPLETE:
            what = f"score {trial.value:.3f}"
        elif trial.state == TrialState.PRUNED:
            what = f"pruned ({attrs.get('pruned_reason', '')})"
        else:
            what = trial.state.name.lower()
        retried = RetryHeartbeatStaleTrialCallback.retried_trial_number(trial)
        retry = f" (retry of trial {retried})" if retried is not None else ""
        retry += " (ind_sb3's defaults)" if attrs.get("defaults") else ""
        print(
            f"trial {trial.number}{retry} [worker {worker}]: {what}, crash rate "
            f"{attrs.get('crash_rate', float('nan')):.0%}, {attrs.get('train_episodes', 0)} episodes in "
            f"{attrs.get('wall_time_s', 0):.0f} s",
            file=sys.stderr,
            flush=True,
        )

    return print_trial


def run_worker(settings: TuneSettings, worker: int = 0, existing: int = 0) -> None:
    """One worker: run trials on the shared study until the global budget (or ``--timeout``) is reached.

    :param settings: the tuning settings
    :param worker: index of this worker among this command's workers (its sampler seed offset)
    :param existing: trials the study had when the command started (another sampler seed offset)
    """
    optuna.logging.set_verbosity(optuna.logging.ERROR)  # one line per trial comes from _trial_printer
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = open_storage(settings)
    exp = settings.experiment_config()
    points = evaluation_points(per_trial_budget(exp), settings.evals)
    study = optuna.load_study(
        study_name=settings.study,
        storage=storage,
        sampler=make_sampler(settings, worker, existing),
        pruner=make_pruner(settings, points),
    )
    if budget_used(study) >= settings.trials:
        return
    study.optimize(
        Objective(settings),
        timeout=settings.timeout,
        catch=(OverBudget,),
        callbacks=[
            optuna.study.MaxTrialsCallback(settings.trials, states=BUDGET_STATES),
            _trial_printer(worker),
        ],
    )


def _worker_process(settings: TuneSettings, worker: int, existing: int) -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker: the networks are small, the workers many
    try:
        run_worker(settings, worker, existing)
    except KeyboardInterrupt:
        sys.exit(130)


def run_workers(settings: TuneSettings, existing: int, remaining: int) -> int:
    """Run ``settings.workers`` workers (this process is worker 0); return how many worker processes failed.

    :param settings: the tuning settings
    :param existing: trials the study had when the command started
    :param remaining: budget left; no more workers than that are started
    """
    n_workers = max(1, min(settings.workers, remaining))
    context = multiprocessing.get_context("spawn")  # no forked torch / pygame / DB connection state
    children = [
        context.Process(target=_worker_process, args=(settings, i, existing), name=f"ind_sb3-tune-{i}")
        for i in range(1, n_workers)
    ]
    for child in children:
        child.start()
    try:
        if n_workers > 1:
            import torch

            torch.set_num_threads(1)
        run_worker(settings, 0, existing)
    except BaseException:
        # A Ctrl-C in the terminal reaches the workers too: each fails its trial and leaves. Give them a moment,
        # since a worker terminated while it writes to the journal file leaves its lock behind (the next run then
        # waits Optuna's grace period for it). Workers still running are terminated: their trials are failed and
        # retried by the next run (heartbeat / dead pid).
        deadline = time.monotonic() + _WORKER_EXIT_GRACE_S
        for child in children:
            child.join(timeout=max(0.0, deadline - time.monotonic()))
        for child in children:
            if child.is_alive():
                child.terminate()
        raise
    finally:
        for child in children:
            child.join()
    return sum(1 for child in children if child.exitcode != 0)


def _ray_worker(job: tuple[TuneSettings, int, int]) -> int:
    """One tuning worker as a Ray task (Optuna stays the tuning engine: Ray only places the worker)."""
    settings, worker, existing = job
    import torch

    torch.set_num_threads(1)
    run_worker(settings, worker, existing)
    return worker


def run_ray_workers(settings: TuneSettings, existing: int, remaining: int, address: str | None) -> int:
    """Run ``settings.workers`` workers as tasks on a Ray cluster; return how many failed.

    Every worker opens the same storage, so it must be reachable from every machine: a PostgreSQL URL (or, on
    one machine or a shared filesystem, a journal file, made absolute here since tasks do not run in this folder).

    :raises ConfigError: when the cluster cannot be reached
    """
    if storage_kind(settings.storage) == "journal":
        settings = dataclasses.replace(settings, storage=str(Path(settings.storage).resolve()))
    ray_cluster.connect(address)
    failures = 0

    def done(job: tuple[TuneSettings, int, int], result: Any, error: BaseException | None) -> None:
        nonlocal failures
        if error is not None:
            failures += 1
            print(f"worker {job[1]} failed: {type(error).__name__}: {error}", file=sys.stderr)

    n_workers = max(1, min(settings.workers, remaining))
    try:
        jobs = [(settings, worker, existing) for worker in range(n_workers)]
        ray_cluster.run_on_cluster(jobs, _ray_worker, done, cpus_per_job=1, max_retries=0)
    finally:
        ray_cluster.disconnect()
    return failures
