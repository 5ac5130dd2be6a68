"""The study: its sampler and pruner, the evaluation points of a trial, creating or resuming it, its budget of
trials, and the release of trials whose worker died.
"""

from __future__ import annotations

import os
import socket
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import optuna
from optuna.storages import BaseStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import max_episode_steps
from ind_sb3.envs.scenarios import scenario_name
from ind_sb3.learners.agents import accepted_hyperparams, resolved_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.tuning.settings import BUDGET_STATES, TuneSettings
from ind_sb3.tuning.storage import creation_lock, storage_kind

_SAMPLER_SEED_STRIDE = 10_007  # workers of later runs of a study get other seeds than those of earlier runs


def make_sampler(settings: TuneSettings, worker: int, existing: int) -> optuna.samplers.BaseSampler:
    """One worker's TPE sampler, seeded from ``settings.sampler_seed`` when it is given.

    :param worker: index of the worker among its command's workers
    :param existing: trials the study had when the command started
    """
    seed = None
    if settings.sampler_seed is not None:
        # Distinct per worker (they would otherwise sample the same points), and per run of the study: TPE's
        # random startup trials restart their random stream with the seed.
        seed = settings.sampler_seed + worker + _SAMPLER_SEED_STRIDE * existing
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        # constant_liar: a worker treats the others' running trials as bad, so it samples elsewhere.
        return optuna.samplers.TPESampler(seed=seed, constant_liar=True)


def evaluation_points(budget: int, evals: int) -> list[int]:
    """Training progress (shared episodes, or timesteps per model) at which a trial is evaluated.

    :param budget: the per-trial budget
    :param evals: number of evaluations, the last one at the end of training
    """
    return [round(budget * k / evals) for k in range(1, evals + 1)]


def make_pruner(settings: TuneSettings, points: Sequence[int]) -> optuna.pruners.BasePruner:
    """The pruner. The median pruner never prunes at the first evaluations (a third of them), which are mostly
    noise; successive halving and Hyperband use the evaluations as rungs, from the first one to the full budget.
    """
    warmup = points[min(len(points) // 3, len(points) - 1)]
    if settings.pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=settings.startup_trials, n_warmup_steps=warmup)
    if settings.pruner == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=max(points[0], 1), reduction_factor=3)
    if settings.pruner == "hyperband":
        # Brackets of successive halving from the first evaluation up to the full budget (the last evaluation),
        # so the largest resource is the budget the tuned configuration is benchmarked at.
        return optuna.pruners.HyperbandPruner(
            min_resource=max(points[0], 1), max_resource=points[-1], reduction_factor=3
        )
    return optuna.pruners.NopPruner()


def default_point(settings: TuneSettings) -> dict[str, Any]:
    """The raw parameters of ind_sb3's defaults in the study's space (per agent: one copy per agent prefix)."""
    point = ALGORITHMS[settings.algo].default_point
    if not settings.per_agent:
        return dict(point)
    agents = [f"agent_{i}" for i in range(settings.experiment_config().n_agents)]
    return {f"{agent}.{name}": value for agent in agents for name, value in point.items()}


#: The command-line flag of each setting a study records (:meth:`TuneSettings.identity`).
_IDENTITY_FLAGS = {
    "algo": "--algo",
    "episodes": "--episodes",
    "timesteps": "--timesteps",
    "seed": "--seed",
    "eval_episodes": "--eval-episodes",
    "evals": "--evals",
    "eval_seed": "--eval-seed",
}
#: Short labels of a setting in a suggested new study name (``paper-dqn-ep50``).
_NAME_LABELS = {"episodes": "ep", "timesteps": "ts", "seed": "seed", "eval_episodes": "eval", "evals": "evals"}


def settings_mismatch(study: str, recorded: Mapping[str, Any], identity: Mapping[str, Any]) -> str:
    """The one line refusing to resume ``study`` with other settings: what differs, the flags that resume it
    as it was created, and a ``--study`` name of its own for the new settings.

    :param recorded: the settings the stored study was created with
    :param identity: this command's settings (:meth:`TuneSettings.identity`)
    """
    differing = [key for key in identity if recorded.get(key) != identity[key]]
    created = ", ".join(f"{key}={recorded.get(key)!r}" for key in differing)
    given = ", ".join(f"{key}={identity[key]!r}" for key in differing)
    resume: list[str] = []
    for key in differing:
        value = recorded.get(key)
        if key in ("experiment", "env_hash"):
            text = f"--config of experiment {recorded.get('experiment')!r} with its env as it was"
            if text not in resume:
                resume.append(text)
        elif key == "per_agent":
            resume.append("--per-agent" if value else "no --per-agent")
        elif key in _IDENTITY_FLAGS and value is not None:
            resume.append(f"{_IDENTITY_FLAGS[key]} {value}")
    labels = [f"{_NAME_LABELS[key]}{identity[key]}" for key in differing if key in _NAME_LABELS and identity[key]]
    if identity.get("per_agent") and "per_agent" in differing:
        labels.append("per-agent")
    new_name = "-".join([study, *labels]) if labels else f"{study}-2"
    return (
        f"study {study!r} was created with {created}, this command has {given}: resume it with "
        f"{' '.join(resume) or 'its own settings'}, or start a new study with --study {new_name}"
    )


def create_or_load_study(settings: TuneSettings, storage: BaseStorage) -> optuna.Study:
    """Create the study, or load it to resume; a resumed study must have been created with the same setup.

    A new study's first trial is ind_sb3's defaults (:attr:`ind_sb3.learners.algorithms.Algorithm.default_point`),
    enqueued once by the worker that created the study. On PostgreSQL the creation, the record of the setup and
    that enqueue run under :func:`~ind_sb3.tuning.storage.creation_lock`: a worker started at the same moment
    loads the study only once it is complete.

    :raises ConfigError: when the stored study was created with another algorithm, budget, evaluation or env
    """
    identity = settings.identity()
    point = default_point(settings)
    with creation_lock(settings.storage):  # held briefly: everything that can be computed before is
        try:  # exactly one of several workers started at once creates the study (the storage serialises it)
            study = optuna.create_study(storage=storage, study_name=settings.study, direction="maximize")
            created = True
        except optuna.exceptions.DuplicatedStudyError:
            study = optuna.load_study(storage=storage, study_name=settings.study)
            created = False
        if study.direction != optuna.study.StudyDirection.MAXIMIZE:
            raise ConfigError(f"study {settings.study!r} exists and minimizes; ind_sb3 studies maximize the score")
        recorded = study.user_attrs.get("ind_sb3")
        if recorded is None:  # a new study (or, without the lock, one whose creator has not recorded its setup yet)
            study.set_user_attr("ind_sb3", identity)
        elif recorded != identity:
            raise ConfigError(settings_mismatch(settings.study, recorded, identity))
        if created and point:
            study.enqueue_trial(point, user_attrs={"defaults": True})
    return study


def budget_used(study: optuna.Study) -> int:
    """Trials that count against ``--trials``: complete, pruned and running."""
    return len(study.get_trials(deepcopy=False, states=BUDGET_STATES))


def worker_id() -> str:
    """``host:pid`` of this process, recorded on each trial it runs (see :func:`release_dead_trials`)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def release_dead_trials(study: optuna.Study, settings: TuneSettings) -> list[int]:
    """Fail the running trials whose worker died, and enqueue their retries; return their numbers.

    RDB storages do this with heartbeats (:func:`optuna.storages.fail_stale_trials`). The journal file has
    none, but it serves one machine: a running trial whose worker process (recorded as ``host:pid`` when the
    trial starts) no longer exists on this host will never finish. (A trial killed between its start and that
    record stays RUNNING and keeps one unit of the budget.)
    """
    if storage_kind(settings.storage) == "rdb":
        running = {t.number for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
        failed = study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
        return sorted(t.number for t in failed if t.number in running)
    host = socket.gethostname()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=settings.max_retry)
    released = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        worker_host, _, pid = str(trial.user_attrs.get("worker", "")).rpartition(":")
        # A retry inherits its failed trial's user attributes: "worker_trial" tells whose "worker" they are.
        if trial.user_attrs.get("worker_trial") != trial.number:
            continue
        if worker_host != host or not pid.isdigit() or _pid_alive(int(pid)):
            continue
        try:
            study.tell(trial.number, state=TrialState.FAIL)
        except (optuna.exceptions.UpdateFinishedTrialError, ValueError):
            continue  # another worker released it first
        failed_trial = next(t for t in study.get_trials(deepcopy=True) if t.number == trial.number)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            retry(study, failed_trial)
        released.append(trial.number)
    return released


class _EndOfRange:
    """A :class:`~ind_sb3.learners.algorithms.spaces.Suggester` that always suggests the low (or the high) end of
    each range, and the smallest (or largest) of numeric choices: a search space's extremes without a study."""

    def __init__(self, high: bool) -> None:
        self.high = high

    def suggest_float(self, name: str, low: float, high: float, *, log: bool = False) -> float:
        return high if self.high else low

    def suggest_int(self, name: str, low: int, high: int, *, log: bool = False) -> int:
        return high if self.high else low

    def suggest_categorical(self, name: str, choices: Sequence[Any]) -> Any:
        numeric = all(isinstance(c, int | float) and not isinstance(c, bool) for c in choices)
        if numeric:
            return max(choices) if self.high else min(choices)
        return choices[-1] if self.high else choices[0]


def first_update_range(algo: str, scenario: str | None = None) -> tuple[str, int, int] | None:
    """The hyperparameter that sets how many env steps a model takes before its first gradient step, and the
    smallest and largest value the study's search space samples for it (with ind_sb3's defaults for what the
    space leaves alone): ``learning_starts`` for off-policy algorithms (DQN, QR-DQN), ``n_steps`` (the rollout)
    for on-policy ones (PPO, A2C, TRPO, RecurrentPPO). None for an algorithm that has neither.
    """
    algorithm = ALGORITHMS[algo]
    if algorithm.on_policy:
        key = "n_steps"
    elif "learning_starts" in accepted_hyperparams(algo):
        key = "learning_starts"
    else:
        return None
    values = [
        int(resolved_hyperparams(algo, algorithm.space(_EndOfRange(high))[0], scenario)[key]) for high in (False, True)
    ]
    return key, min(values), max(values)


def budget_warning(settings: TuneSettings) -> str | None:
    """One ``warning:`` line when a trial's budget is too short for the search space to change anything, or None.

    A model takes no gradient step before ``learning_starts`` env steps (off-policy), or before its first full
    rollout of ``n_steps`` in an episode budget (on-policy; a ``--timesteps`` budget always finishes the
    rollout, as SB3's ``learn`` does). A trial whose models take no gradient step scores as its untrained
    networks, whatever its learning rate: when that holds for every value the space samples, every trial with the
    same network widths ties and the "best" trial is chance.
    """
    exp = settings.experiment_config()
    found = first_update_range(settings.algo, scenario_name(exp.env_id))
    if found is None:
        return None
    key, smallest, largest = found
    if exp.timesteps is not None:
        if key == "n_steps":
            return None
        steps, how, per_episode = exp.timesteps, "exactly", 0
    else:
        assert exp.episodes is not None
        per_episode = max_episode_steps(exp.env)
        steps, how = exp.episodes * per_episode, "at most"
    # Off-policy SB3 trains once num_timesteps > learning_starts; on-policy once a rollout of n_steps is full.
    learns = (lambda value: steps > value) if key == "learning_starts" else (lambda value: steps >= value)
    if learns(largest):
        return None
    what = f"each trial has {how} {steps} env steps per model"
    if exp.episodes is not None:
        what += f" ({exp.episodes} episodes x {per_episode} steps)"
    relation = "not above" if key == "learning_starts" else "below"
    space = f"{key} the {settings.algo} search space samples ({smallest}-{largest})"
    needed = largest + 1 if key == "learning_starts" else largest
    if exp.episodes is not None:
        raise_it = f"raise --episodes to {-(-needed // per_episode)} or more for every trial to learn"
    else:
        raise_it = f"raise --timesteps to {needed} or more for every trial to learn"
    if not learns(smallest):
        return (
            f"warning: {what}, {relation} every {space}: no trial takes a gradient step, every trial scores as its "
            f"untrained networks; {raise_it}"
        )
    cut = steps if key == "learning_starts" else steps + 1
    return (
        f"warning: {what}, {relation} some {space}: trials that sample {key} {cut} or more take no gradient "
        f"step and score as their untrained networks; {raise_it}"
    )
