"""``python -m ind_sb3.tune``: Optuna tuning of the independent learners (idqn / ippo) on an experiment.

Examples::

    python -m ind_sb3.tune --algo dqn --trials 40 --episodes 200              # embedded journal file
    python -m ind_sb3.tune --algo ppo --trials 40 --episodes 200 --workers 2  # two processes, one study
    python -m ind_sb3.tune --algo dqn --trials 100 --episodes 200 \\
        --storage postgresql://postgres@db-host:5432/optuna                 # same command on every machine

A trial trains one SB3 model per agent (every agent uses ``--algo``; one hyperparameter set shared by all
agents, or one set per agent with ``--per-agent``) on the experiment for the per-trial budget, evaluates the
models ``--evals`` times during training on held-out scenes (the same scenes for every trial), reports each
joint score to the pruner, and returns the last evaluation's joint score. Diverged trials (NaN losses, scores
or weights) are pruned, not crashed.

``--trials`` is the study's total of finished (complete or pruned) trials, counted over every worker and every
run: rerunning the same command resumes the study and only runs what is missing.

Outputs, written when the workers are done (or with ``--report`` alone): ``<out>/trials.csv``,
``<out>/history.png``, ``<out>/importance.png``, and the best trial as an experiment YAML (``--export``) for
``python -m ind_sb3.run --config`` and ``python -m ind_sb3.benchmark --config ... --algos idqn``. The export
records the study and trial it came from; an existing export of another study is never replaced unless
``--export`` names the file or ``--force`` is given (the command refuses before any trial runs).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import multiprocessing
import os
import random
import re
import shlex
import socket
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages import BaseStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import FrozenTrial, TrialState
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger

from ind_sb3.agents import ALGORITHMS, DEFAULT_HYPERPARAMS, build_model, validate_hyperparams
from ind_sb3.cli import ArgumentParser
from ind_sb3.config import ConfigError, ExperimentConfig, build_experiment, closest, load_yaml
from ind_sb3.coordinator import AgentVecEnv, Coordinator, Progress
from ind_sb3.env import HighwayMultiAgentEnv
from ind_sb3.evaluate import ModelPolicy, evaluate_policy, evaluation_seeds, summarize_episodes
from ind_sb3.features import EXTRACTOR_DEFAULTS, validate_extractor_kwargs
from ind_sb3.results.metrics import METRICS

try:
    from tuning import spaces
except ModuleNotFoundError as exc:  # pragma: no cover  (an install that does not package tuning/)
    raise ModuleNotFoundError(
        "ind_sb3.tune needs the tuning package (tuning/spaces.py): run from the repository root, or install "
        "ind_sb3 with tuning* in pyproject's packages"
    ) from exc

#: The evaluation seed of tuning (see :func:`ind_sb3.evaluate.evaluation_seeds`): its scenes are held out from
#: training like every evaluation scene, and also differ from the scenes the benchmark evaluates runs on
#: (evaluation seed = run seed, 0, 1, 2 ...), so the tuned method is not selected on its test scenes.
TUNING_EVAL_SEED = 999

#: Trial states that use up the ``--trials`` budget. RUNNING counts so that N workers together never start
#: more than the budget; FAIL does not (a killed worker's trial is retried), nor WAITING (a queued retry).
BUDGET_STATES = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)

PRUNERS = ("median", "halving", "none")
RDB_SCHEMES = ("sqlite", "postgresql", "mysql")
_SAMPLER_SEED_STRIDE = 10_007  # workers of later runs of a study get other seeds than those of earlier runs

#: PostgreSQL advisory lock ("ind_sb3" in ASCII) under which a worker creates Optuna's tables, and creates a study
#: with its first trial: workers started together on a new database take turns instead of racing (concurrent
#: CREATE TYPE / CREATE TABLE fail with UniqueViolation on pg_type_typname_nsp_index). Advisory locks are per
#: database, and the server releases them when the holding connection ends, also when its worker is killed.
CREATION_LOCK_KEY = int.from_bytes(b"ind_sb3", "big")
#: Seconds a worker waits for that lock before giving up with a message (a creation takes well under a second).
CREATION_LOCK_TIMEOUT_S = 120
#: Attempts at opening an RDB storage whose tables another process is creating at the same moment (SQLite and
#: MySQL have no advisory lock here; on PostgreSQL a process outside ind_sb3 may be creating them).
_CREATION_ATTEMPTS = 5


@dataclasses.dataclass
class TuneSettings:
    """Everything a tuning worker needs; plain data, so that spawned worker processes receive it pickled."""

    algo: str
    """Algorithm of every agent (dqn: idqn, ppo: ippo)."""
    config: str
    """The experiment YAML the study tunes on."""
    experiment: dict[str, Any]
    """Raw experiment data: the YAML with ``algo``, the trials' ``seed`` and the per-trial budget applied."""
    study: str
    """Study name."""
    storage: str
    """RDB URL (``sqlite:///...``, ``postgresql://...``) or path of the journal file."""
    trials: int
    """Finished (complete or pruned) trials the study should have, over every worker and run."""
    workers: int = 1
    """Worker processes on this machine, each running ``study.optimize`` on the shared storage."""
    timeout: float | None = None
    """Seconds after which a worker starts no new trial (running trials finish)."""
    eval_episodes: int = 20
    """Evaluation episodes per evaluation."""
    evals: int = 4
    """Evaluations per trial, evenly spaced over its budget; the last one is the trial's value."""
    eval_seed: int = TUNING_EVAL_SEED
    """Evaluation seed: every evaluation of every trial runs on the same scenes."""
    pruner: str = "median"
    """median, halving or none."""
    startup_trials: int = 5
    """Trials the median pruner never prunes (it needs completed trials to compare with)."""
    sampler_seed: int | None = None
    """Seed of the TPE sampler; worker i uses seed + i, plus an offset per run of the study (``_sampler``)."""
    per_agent: bool = False
    """Sample one hyperparameter set per agent instead of one shared by all agents."""
    out: str = ""
    """Folder of trials.csv, history.png and importance.png."""
    export: str = ""
    """Experiment YAML written with the best trial's hyperparameters."""
    replace_export: bool = False
    """Replace ``export`` even if it holds another study's export (``--export`` named it, or ``--force``)."""
    heartbeat: int = 10
    """RDB storages: seconds between a running trial's heartbeats."""
    grace_period: int = 30
    """RDB storages: a running trial without a heartbeat for this long is failed (and retried)."""
    max_retry: int = 3
    """How often a failed (killed) trial is retried."""
    command: str = ""
    """The command line, for the exported YAML's header."""

    def experiment_config(self) -> ExperimentConfig:
        return build_experiment(self.experiment)

    def identity(self) -> dict[str, Any]:
        """What must not change when a study is resumed: trials of different setups are not comparable."""
        from ind_sb3.run_folder import config_hash

        exp = self.experiment_config()
        return {
            "experiment": exp.name,
            "env_hash": config_hash({"env_id": exp.env_id, "env": exp.env}),
            "algo": self.algo,
            "per_agent": self.per_agent,
            "episodes": exp.episodes,
            "timesteps": exp.timesteps,
            "seed": exp.seed,
            "eval_episodes": self.eval_episodes,
            "evals": self.evals,
            "eval_seed": self.eval_seed,
        }


# ------------------------------------------------------------------------------------------------------------
# Storage and study
# ------------------------------------------------------------------------------------------------------------


def _shown_url(url: str) -> str:
    """The URL for messages and file headers, without its password."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # an unparsable URL is shown as given: it has no password field then
        return url


def storage_kind(storage: str) -> str:
    """``"rdb"`` or ``"journal"``.

    :raises ConfigError: for any other URL scheme, or a file path that is not a ``.log`` journal
    """
    accepted = "sqlite:///FILE.db, postgresql://USER@HOST:PORT/DB, or a journal file path ending in .log"
    if "://" in storage:
        scheme = storage.split("://", 1)[0].split("+", 1)[0].lower()
        if scheme in RDB_SCHEMES:
            return "rdb"
        raise ConfigError(f"unsupported storage URL {_shown_url(storage)!r}: give {accepted}")
    if storage.endswith(".log"):
        return "journal"
    raise ConfigError(f"unsupported storage {storage!r}: give {accepted}")


def _rdb_url(url: str) -> str:
    # SQLAlchemy 2.1 maps a bare postgresql:// to psycopg 3; ind_sb3 depends on psycopg2.
    return "postgresql+psycopg2://" + url.split("://", 1)[1] if url.startswith("postgresql://") else url


def _engine_kwargs(url: str) -> dict[str, Any]:
    engine_kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("postgresql"):
        # An unreachable host fails in seconds, not after the OS's TCP timeout.
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    return engine_kwargs


@contextlib.contextmanager
def creation_lock(storage: str) -> Iterator[None]:
    """Hold ind_sb3's PostgreSQL advisory lock (:data:`CREATION_LOCK_KEY`) on the storage's database.

    Other storages get no lock: the journal file serialises its writers itself, SQLite and MySQL rely on the
    retry of :func:`open_storage`. The lock lives on its own autocommit connection, so no transaction stays open
    while it is held.

    :param storage: the storage URL or journal path, as given on the command line
    :raises ConfigError: when another holder kept the lock for :data:`CREATION_LOCK_TIMEOUT_S` seconds
    :raises sqlalchemy.exc.OperationalError: when the server cannot be reached
    """
    url = _rdb_url(storage)
    if not url.startswith("postgresql"):
        yield
        return
    import sqlalchemy

    engine = sqlalchemy.create_engine(
        url,
        poolclass=sqlalchemy.pool.NullPool,
        isolation_level="AUTOCOMMIT",
        connect_args=_engine_kwargs(url).get("connect_args", {}),
    )
    try:
        with engine.connect() as connection:
            connection.execute(sqlalchemy.text(f"SET lock_timeout = '{CREATION_LOCK_TIMEOUT_S}s'"))
            try:
                connection.execute(sqlalchemy.text("SELECT pg_advisory_lock(:key)"), {"key": CREATION_LOCK_KEY})
            except sqlalchemy.exc.OperationalError as exc:
                if getattr(exc.orig, "pgcode", None) != "55P03":  # lock_not_available: the timeout
                    raise
                raise ConfigError(
                    f"storage {_shown_url(storage)}: waited {CREATION_LOCK_TIMEOUT_S} s for another worker to "
                    f"finish creating Optuna's tables or the study (advisory lock {CREATION_LOCK_KEY} is held: "
                    "see pg_locks)"
                ) from None
            try:
                yield
            finally:
                # A failed unlock must not hide the body's exception: closing the connection releases the lock.
                with contextlib.suppress(sqlalchemy.exc.SQLAlchemyError):
                    connection.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:key)"), {"key": CREATION_LOCK_KEY})
    finally:
        engine.dispose()


def _lost_creation_race(exc: Exception) -> bool:
    # Another process created a table, type or version row between Optuna's check and its CREATE / INSERT.
    import sqlalchemy.exc

    return isinstance(exc, sqlalchemy.exc.IntegrityError) or "already exists" in str(exc).lower()


def open_storage(settings: TuneSettings) -> BaseStorage:
    """Open the study's storage: Optuna's RDB storage with heartbeats, or an embedded journal file.

    RDB storages record a heartbeat of every running trial; a trial whose worker died (no heartbeat for
    ``grace_period`` seconds) is failed by the next worker that starts a trial, and
    :class:`~optuna.storages.RetryHeartbeatStaleTrialCallback` enqueues a copy with the same parameters. The
    journal file has no heartbeats: :func:`release_dead_trials` does the same for trials of dead local
    processes.

    Optuna creates its tables on first use. Workers started together on a new database would race to create
    them: on PostgreSQL one creates them under :func:`creation_lock` while the others wait; on every RDB, an
    attempt that still lost such a race (a duplicate table, type or row) is retried.

    :raises ConfigError: when the URL is unsupported, the storage cannot be reached, or its tables cannot be
        created or read
    """
    import sqlalchemy.exc

    if storage_kind(settings.storage) == "journal":
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        path = Path(settings.storage)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path)))
        except OSError as exc:
            raise ConfigError(f"cannot open journal storage {str(path)!r}: {exc.strerror or exc}") from None
    url = _rdb_url(settings.storage)
    shown = _shown_url(settings.storage)

    def first_line(exc: BaseException) -> str:
        cause = exc.orig if isinstance(exc, sqlalchemy.exc.DBAPIError) and exc.orig is not None else exc
        return (str(cause).strip().splitlines() or [type(exc).__name__])[0]

    try:
        with creation_lock(settings.storage):
            for attempt in range(1, _CREATION_ATTEMPTS + 1):
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                        return optuna.storages.RDBStorage(
                            url,
                            engine_kwargs=_engine_kwargs(url),
                            heartbeat_interval=settings.heartbeat,
                            grace_period=settings.grace_period,
                            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                                max_retry=settings.max_retry
                            ),
                        )
                except sqlalchemy.exc.DBAPIError as exc:
                    if attempt == _CREATION_ATTEMPTS or not _lost_creation_race(exc):
                        raise
                    time.sleep(random.uniform(0.1, 0.3) * attempt)  # let the winner finish its tables
    except ConfigError:  # creation_lock's message (ConfigError is a ValueError: keep it from the next branch)
        raise
    except (sqlalchemy.exc.ArgumentError, ImportError, ValueError) as exc:  # unparsable URL, unknown driver
        raise ConfigError(f"bad storage URL {shown}: {first_line(exc)}") from None
    except sqlalchemy.exc.OperationalError as exc:
        if _lost_creation_race(exc):
            raise ConfigError(f"storage {shown}: creating Optuna's tables failed: {first_line(exc)}") from None
        raise ConfigError(f"cannot connect to storage {shown}: {first_line(exc)}") from None
    except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError, RuntimeError) as exc:
        # Not the URL's fault: e.g. a lost creation race after every retry, missing privileges, or tables of
        # an Optuna version this one cannot read (RuntimeError, with Optuna's upgrade command).
        raise ConfigError(f"storage {shown}: creating or reading Optuna's tables failed: {first_line(exc)}") from None
    raise AssertionError("unreachable: the last attempt returns or raises")


def _sampler(settings: TuneSettings, worker: int, existing: int) -> optuna.samplers.BaseSampler:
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
    """The pruner; it never prunes at the first evaluations (a third of them), which are mostly noise."""
    warmup = points[min(len(points) // 3, len(points) - 1)]
    if settings.pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=settings.startup_trials, n_warmup_steps=warmup)
    if settings.pruner == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=max(points[0], 1), reduction_factor=3)
    return optuna.pruners.NopPruner()


def _budget(exp: ExperimentConfig) -> int:
    budget = exp.episodes if exp.episodes is not None else exp.timesteps
    assert budget is not None  # build_experiment requires one of them
    return budget


def default_point(settings: TuneSettings) -> dict[str, Any]:
    """The raw parameters of ind_sb3's defaults in the study's space (per agent: one copy per agent prefix)."""
    point = spaces.DEFAULT_POINTS.get(settings.algo, {})
    if not settings.per_agent:
        return dict(point)
    agents = [f"agent_{i}" for i in range(settings.experiment_config().n_agents)]
    return {f"{agent}.{name}": value for agent in agents for name, value in point.items()}


def create_or_load_study(settings: TuneSettings, storage: BaseStorage) -> optuna.Study:
    """Create the study, or load it to resume; a resumed study must have been created with the same setup.

    A new study's first trial is ind_sb3's defaults (:data:`tuning.spaces.DEFAULT_POINTS`), enqueued once by
    the worker that created the study. On PostgreSQL the creation, the record of the setup and that enqueue run
    under :func:`creation_lock`: a worker started at the same moment loads the study only once it is complete.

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
            key = next(k for k in identity if recorded.get(k) != identity[k])
            raise ConfigError(
                f"study {settings.study!r} was created with {key}={recorded.get(key)!r}, this command has "
                f"{key}={identity[key]!r}; resume it with its own settings, or pick another --study"
            )
        if created and point:
            study.enqueue_trial(point, user_attrs={"defaults": True})
    return study


def budget_used(study: optuna.Study) -> int:
    """Trials that count against ``--trials``: complete, pruned and running."""
    return len(study.get_trials(deepcopy=False, states=BUDGET_STATES))


def _worker_id() -> str:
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


# ------------------------------------------------------------------------------------------------------------
# One trial: sample, train with evaluations, report
# ------------------------------------------------------------------------------------------------------------

AgentParams = tuple[dict[str, Any], dict[str, Any]]
"""One agent's full SB3 kwargs (ind_sb3's defaults with the sampled values) and extractor kwargs."""


def sample_agent_params(
    trial: spaces.Suggester, algo: str, agents: Sequence[str], per_agent: bool
) -> dict[str, AgentParams]:
    """Sample the trial's hyperparameters: one set for all agents, or one per agent (``agent_i.<param>``).

    :raises ConfigError: when the search space produced a set SB3 would reject (a bug in :mod:`tuning.spaces`)
    """
    space = spaces.SPACES[algo]
    if per_agent:
        sampled = {agent: space(spaces.PrefixedTrial(trial, f"{agent}.")) for agent in agents}
    else:
        shared = space(trial)
        sampled = dict.fromkeys(agents, shared)
    params: dict[str, AgentParams] = {}
    for agent, (hyperparams, extractor) in sampled.items():
        validate_hyperparams(algo, hyperparams)
        validate_extractor_kwargs(extractor)
        params[agent] = ({**DEFAULT_HYPERPARAMS[algo], **hyperparams}, {**EXTRACTOR_DEFAULTS, **extractor})
    return params


class Diverged(Exception):
    """Training produced NaN or infinite values (losses, action probabilities, weights)."""


_NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


def _is_divergence(exc: BaseException) -> bool:
    # torch distributions raise ValueError ("... found invalid values: tensor([[nan, ...") and
    # torch.multinomial RuntimeError ("probability tensor contains either inf, nan or element < 0") when a
    # network blew up.
    return isinstance(exc, ValueError | RuntimeError | FloatingPointError) and bool(_NON_FINITE.search(str(exc)))


def _check_finite(models: Mapping[str, BaseAlgorithm]) -> None:
    # A DQN whose Q-network went NaN raises nothing: argmax over NaN still returns an action.
    for agent, model in models.items():
        for name, tensor in model.policy.state_dict().items():
            if tensor.is_floating_point() and not bool(tensor.isfinite().all()):
                raise Diverged(f"{agent}'s {name} has non-finite values")


def evaluate_models(
    policy: ModelPolicy, env: HighwayMultiAgentEnv, seeds: Sequence[int], algos: Mapping[str, str]
) -> dict[str, dict[str, float]]:
    """Deterministic evaluation on the given scenes; :func:`ind_sb3.evaluate.summarize_episodes` of it."""
    return summarize_episodes(evaluate_policy(policy, env, seeds, algos=algos).frame())


EvaluationCallback = Callable[[int, dict[str, dict[str, float]]], None]


def build_agent_models(
    exp: ExperimentConfig, env: HighwayMultiAgentEnv, params: Mapping[str, AgentParams]
) -> dict[str, BaseAlgorithm]:
    """One model per agent with its own hyperparameters (agent i seeded with ``exp.seed + i``), no logging.

    :func:`ind_sb3.training.build_models` takes one set per algorithm from the experiment; ``--per-agent``
    needs one per agent.
    """
    models = {}
    for i, (agent, algo) in enumerate(zip(env.possible_agents, exp.algo, strict=True)):
        hyperparams, extractor = params[agent]
        vec_env = AgentVecEnv(env.observation_space(agent), env.action_space(agent))
        model = build_model(algo, vec_env, seed=exp.seed + i, hyperparams=hyperparams, extractor=extractor)
        model.set_logger(Logger(folder=None, output_formats=[]))
        models[agent] = model
    return models


def train_and_evaluate(
    exp: ExperimentConfig,
    params: Mapping[str, AgentParams],
    points: Sequence[int],
    seeds: Sequence[int],
    on_evaluation: EvaluationCallback,
    progress: Progress | None = None,
) -> Progress:
    """Train one model per agent on the experiment, evaluating them at ``points`` of the budget.

    Intermediate evaluations run in the coordinator's ``on_episode`` callback: every model's ``learn()`` is then
    suspended waiting for the coordinator, so ``predict`` is safe; they use a separate env, so the training
    episodes are untouched. The last evaluation runs after training. ``on_evaluation(step, summary)`` may
    raise (to prune): the coordinator then stops every model's ``learn()`` and the exception propagates.

    :param exp: the experiment (its budget, seed and env; ``exp.algo`` per agent)
    :param params: each agent's hyperparameters
    :param points: training progress at each evaluation (shared episodes, or timesteps per model)
    :param seeds: evaluation env seeds
    :param on_evaluation: called with the point and :func:`evaluate_models`'s summary
    :param progress: counters updated in place, so a caller still has them when training stops early
    :raises Diverged: when training produced non-finite values
    """
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    eval_env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    progress = progress if progress is not None else Progress()
    try:
        models = build_agent_models(exp, env, params)
        algos = dict(zip(env.possible_agents, exp.algo, strict=True))
        policy = ModelPolicy(models, "-".join(sorted(set(exp.algo))))
        pending = list(points[:-1])

        def evaluate(step: int) -> None:
            _check_finite(models)
            on_evaluation(step, evaluate_models(policy, eval_env, seeds, algos))

        def on_episode(records: Any, current: Progress) -> None:
            done = current.episodes if exp.episodes is not None else min(current.agent_steps.values())
            passed = [point for point in pending if done >= point]
            if passed:
                # Long episodes can pass several points at once: one evaluation, at the latest of them.
                del pending[: len(passed)]
                evaluate(passed[-1])

        coordinator = Coordinator(env, models, seed=exp.seed, algos=algos)
        try:
            coordinator.learn(episodes=exp.episodes, timesteps=exp.timesteps, on_episode=on_episode, progress=progress)
        except (ValueError, RuntimeError, FloatingPointError) as exc:
            if _is_divergence(exc):
                raise Diverged(str(exc).strip().splitlines()[0]) from exc
            raise
        evaluate(points[-1])
    finally:
        env.close()
        eval_env.close()
    return progress


class _OverBudget(Exception):
    """A trial started after other workers used up the budget: it fails, uncounted, and the worker stops."""


class Objective:
    """The Optuna objective: the last evaluation's joint score of a training run with the trial's parameters.

    :param settings: the tuning settings
    """

    def __init__(self, settings: TuneSettings) -> None:
        self.settings = settings

    def _check_budget(self, trial: optuna.Trial) -> None:
        # MaxTrialsCallback stops a worker after a trial; two workers finishing at the same moment can both
        # see budget left and both start one. Trial numbers are unique, so the lower numbers win.
        ahead = sum(1 for t in trial.study.get_trials(deepcopy=False, states=BUDGET_STATES) if t.number < trial.number)
        if ahead >= self.settings.trials:
            trial.set_user_attr("over_budget", True)
            trial.study.stop()
            raise _OverBudget(f"trial {trial.number} started after the budget of {self.settings.trials} was used")

    def __call__(self, trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", _worker_id())
        trial.set_user_attr("worker_trial", trial.number)
        self._check_budget(trial)
        settings = self.settings
        exp = settings.experiment_config()
        agents = [f"agent_{i}" for i in range(exp.n_agents)]
        params = sample_agent_params(trial, settings.algo, agents, settings.per_agent)
        trial.set_user_attr("hyperparams", params[agents[0]][0])
        trial.set_user_attr("extractor", params[agents[0]][1])
        if settings.per_agent:
            trial.set_user_attr("per_agent_hyperparams", {a: p[0] for a, p in params.items()})
            trial.set_user_attr("per_agent_extractor", {a: p[1] for a, p in params.items()})
        points = evaluation_points(_budget(exp), settings.evals)
        seeds = evaluation_seeds(settings.eval_seed, settings.eval_episodes)
        scores: list[float] = []
        crash_rates: list[float] = []

        def report(step: int, summary: dict[str, dict[str, float]]) -> None:
            score = float(summary["joint"]["score"])
            scores.append(score)
            crash_rates.append(float(summary["joint"]["crash_rate"]))
            trial.set_user_attr("eval_steps", points[: len(scores)])
            trial.set_user_attr("scores", [s if math.isfinite(s) else str(s) for s in scores])
            trial.set_user_attr("crash_rates", crash_rates)
            for name in (m for m in METRICS if m in summary["joint"]):  # user_attrs_<metric> columns of trials.csv
                trial.set_user_attr(name, float(summary["joint"][name]))
            if not math.isfinite(score):
                trial.set_user_attr("pruned_reason", f"non-finite score {score} at step {step}")
                raise optuna.TrialPruned(f"non-finite score {score} at step {step}")
            trial.report(score, step)
            if step != points[-1] and trial.should_prune():
                trial.set_user_attr("pruned_reason", f"{settings.pruner} pruner at step {step}")
                raise optuna.TrialPruned(f"score {score:.3f} at step {step}")

        progress = Progress()
        start = time.perf_counter()
        try:
            train_and_evaluate(exp, params, points, seeds, report, progress)
        except Diverged as exc:
            trial.set_user_attr("pruned_reason", f"diverged: {exc}")
            raise optuna.TrialPruned(f"diverged: {exc}") from None
        finally:
            trial.set_user_attr("wall_time_s", round(time.perf_counter() - start, 2))
            trial.set_user_attr("train_episodes", progress.episodes)
            trial.set_user_attr("train_env_steps", progress.env_steps)
        return scores[-1]


def _trial_printer(worker: int) -> Callable[[optuna.Study, FrozenTrial], None]:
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


# ------------------------------------------------------------------------------------------------------------
# Workers
# ------------------------------------------------------------------------------------------------------------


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
    points = evaluation_points(_budget(exp), settings.evals)
    study = optuna.load_study(
        study_name=settings.study,
        storage=storage,
        sampler=_sampler(settings, worker, existing),
        pruner=make_pruner(settings, points),
    )
    if budget_used(study) >= settings.trials:
        return
    study.optimize(
        Objective(settings),
        timeout=settings.timeout,
        catch=(_OverBudget,),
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
        for child in children:
            child.terminate()  # their trials are failed and retried by the next run (heartbeat / dead pid)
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
    from ind_sb3.distributed import ray_cluster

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


# ------------------------------------------------------------------------------------------------------------
# Outputs
# ------------------------------------------------------------------------------------------------------------


def write_report(study: optuna.Study, out: Path) -> list[Path]:
    """``trials.csv``, ``history.png`` and (with at least two completed trials) ``importance.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization.matplotlib import plot_optimization_history, plot_param_importances

    from ind_sb3.run_folder import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    written = []
    atomic_write_text(out / "trials.csv", study.trials_dataframe().to_csv(index=False))
    written.append(out / "trials.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the matplotlib backend of optuna.visualization is "experimental"
        plot_optimization_history(study)  # draws on a new current figure
        plt.savefig(out / "history.png", dpi=120, bbox_inches="tight")
        plt.close("all")
        written.append(out / "history.png")
        importance = out / "importance.png"
        completed = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        try:
            if len(completed) < 2:
                raise ValueError("needs at least 2 completed trials")
            # PED-ANOVA is built into Optuna; the default fANOVA evaluator needs scikit-learn.
            evaluator = optuna.importance.PedAnovaImportanceEvaluator()
            plot_param_importances(study, evaluator=evaluator)
            plt.savefig(importance, dpi=120, bbox_inches="tight")
            plt.close("all")
            written.append(importance)
        except (ValueError, RuntimeError, ZeroDivisionError) as exc:
            plt.close("all")
            importance.unlink(missing_ok=True)  # a stale plot of fewer trials would mislead
            print(f"importance.png not written: {exc}", file=sys.stderr)
    return written


#: Header line of an exported YAML recording the study and trial it came from, as JSON after the prefix.
EXPORT_ORIGIN_PREFIX = "# ind_sb3 export origin: "
# Exports written before EXPORT_ORIGIN_PREFIX existed name their study and trial in prose only.
_PROSE_ORIGIN = re.compile(
    r"^# Study '(?P<study>[^']+)' .*\bis trial (?P<trial>\d+), joint score (?P<value>-?\d+(?:\.\d+)?)", re.MULTILINE
)


def export_origin(text: str) -> dict[str, Any] | None:
    """The study and trial an exported YAML came from, read from its header; None if it records none.

    :returns: ``study``, ``trial``, ``value`` (a float, or the text of an older header's rounded score) and,
        for current exports, ``storage`` and ``started`` (the trial's start time, ISO 8601)
    """
    for line in text.splitlines():
        if line.startswith(EXPORT_ORIGIN_PREFIX):
            try:
                origin = json.loads(line[len(EXPORT_ORIGIN_PREFIX) :])
            except json.JSONDecodeError:
                return None
            return origin if isinstance(origin, dict) and {"study", "trial", "value"} <= set(origin) else None
    match = _PROSE_ORIGIN.search(text)
    if match is None:
        return None
    return {"study": match["study"], "trial": int(match["trial"]), "value": match["value"]}


def study_holds(study: optuna.Study, origin: Mapping[str, Any]) -> bool:
    """Whether ``study`` is the study an export came from: same name, and the exported trial is in it.

    The trial must be complete with the recorded value (to the recorded decimals for older headers) and start
    time: a new study under the same name, even one replaying the same trials, started its trials later.
    """
    if origin.get("study") != study.study_name:
        return False
    trial = next((t for t in study.get_trials(deepcopy=False) if t.number == origin.get("trial")), None)
    if trial is None or trial.state != TrialState.COMPLETE or trial.value is None:
        return False
    value = origin["value"]
    if isinstance(value, str):
        decimals = len(value.partition(".")[2])
        same_value = f"{trial.value:.{decimals}f}" == value
    else:
        same_value = trial.value == value
    started = origin.get("started")
    if started is not None:
        same_value = same_value and trial.datetime_start is not None and trial.datetime_start.isoformat() == started
    return same_value


def check_export_target(study: optuna.Study, settings: TuneSettings) -> None:
    """Refuse to replace an existing export of another study, unless ``settings.replace_export``.

    The study an export came from (:func:`export_origin`) may replace it: a resumed study, or ``--report``.

    :raises ConfigError: naming the file, the study it came from, and how to replace it anyway
    """
    path = Path(settings.export)
    if settings.replace_export or not path.exists():
        return
    try:
        origin = export_origin(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        origin = None
    if origin is not None and study_holds(study, origin):
        return
    holds = (
        "records no study it came from"
        if origin is None
        else f"holds trial {origin['trial']} of study {origin['study']!r}"
    )
    raise ConfigError(
        f"{path} {holds}, not a trial of this study ({settings.study!r} on {_shown_url(settings.storage)}): "
        f"not replacing it; give --export {path} (or --force) to replace it, or --export PATH to write elsewhere"
    )


def export_best(study: optuna.Study, settings: TuneSettings) -> Path | None:
    """Write the best trial as an experiment YAML: the original YAML with algo, hyperparams, extractor, tag.

    With ``--per-agent`` an experiment YAML can only hold one set per algorithm: the file gives every agent
    the best trial's ``agent_0`` set (a combination the study did not evaluate, said in its header) and lists
    the per-agent sets in comments. The header records the study and trial (:data:`EXPORT_ORIGIN_PREFIX`).
    Returns None when no trial completed.

    :raises ConfigError: when the file holds another study's export (see :func:`check_export_target`)
    """
    from ind_sb3.run_folder import atomic_write_text

    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    check_export_target(study, settings)
    best = study.best_trial
    data = load_yaml(settings.config)
    data.pop("agents", None)
    data["algo"] = settings.algo
    data["hyperparams"] = {settings.algo: dict(best.user_attrs["hyperparams"])}
    data["extractor"] = dict(best.user_attrs["extractor"])
    data["tag"] = "tuned-per-agent" if settings.per_agent else "tuned"
    build_experiment(data)  # the file must load: fail here rather than in the user's next run
    exp = settings.experiment_config()
    budget = f"{exp.episodes} training episodes" if exp.episodes is not None else f"{exp.timesteps} timesteps"
    finished = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
    learner = f"i{settings.algo}"
    lines = [
        f"Tuned {learner} hyperparameters for experiment {exp.name!r}, written by python -m ind_sb3.tune.",
        f"Study {settings.study!r} ({_shown_url(settings.storage)}): best of {finished} finished trials is "
        f"trial {best.number}, joint score {best.value:.4f}",
        f"(last of {settings.evals} evaluations on {settings.eval_episodes} held-out episodes, evaluation "
        f"seed {settings.eval_seed}, after {budget} per trial with seed {exp.seed}).",
        f"Command: {settings.command}",
        f"Everything but algo, hyperparams, extractor and tag is {settings.config}'s content.",
        f"Benchmark: python -m ind_sb3.benchmark --config {settings.export} --algos {learner} "
        f"(leaderboard name {learner}-{data['tag']}).",
    ]
    origin = {
        "study": settings.study,
        "storage": _shown_url(settings.storage),
        "trial": best.number,
        "value": best.value,
        "started": best.datetime_start.isoformat() if best.datetime_start is not None else None,
    }
    if settings.per_agent:
        lines += [
            "--per-agent study: an experiment YAML holds one set per algorithm, so every agent gets",
            "agent_0's set below, a combination the study did not evaluate. The best trial's per-agent sets:",
        ]
        per_agent = {
            agent: {
                "hyperparams": best.user_attrs["per_agent_hyperparams"][agent],
                "extractor": best.user_attrs["per_agent_extractor"][agent],
            }
            for agent in best.user_attrs["per_agent_hyperparams"]
        }
        lines += ["  " + line for line in yaml.safe_dump(per_agent, sort_keys=False).splitlines()]
    header = "".join(f"# {line}\n" for line in lines) + EXPORT_ORIGIN_PREFIX + json.dumps(origin) + "\n"
    path = Path(settings.export)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, header + yaml.safe_dump(data, sort_keys=False))
    return path


def print_summary(study: optuna.Study, settings: TuneSettings, budget: int | None) -> None:
    counts = {state: len(study.get_trials(deepcopy=False, states=(state,))) for state in TrialState}
    text = ", ".join(f"{n} {state.name.lower()}" for state, n in counts.items() if n)
    of_budget = f" (budget {budget} finished trials)" if budget is not None else ""
    print(f"study {settings.study!r}: {text or 'no trials'}{of_budget}")
    if counts[TrialState.COMPLETE]:
        best = study.best_trial
        print(f"best: trial {best.number}, joint score {best.value:.4f}")
        for key, value in best.user_attrs["hyperparams"].items():
            print(f"  {key}: {value}")
        print(f"  extractor: {best.user_attrs['extractor']}")


# ------------------------------------------------------------------------------------------------------------
# CLI
# ------------------------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m ind_sb3.tune",
        description=__doc__,
    )
    parser.add_argument("--algo", required=True, help="dqn (tunes idqn) or ppo (tunes ippo); every agent uses it")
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
    parser.add_argument("--pruner", default="median", help="median (default), halving or none")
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
    parser.add_argument("--seed", type=int, help="training seed of every trial (default: the YAML's)")
    parser.add_argument("--out", help="folder of trials.csv and the plots (default: tuning/studies/<study>/)")
    parser.add_argument(
        "--export",
        help="experiment YAML of the best trial (default: experiments/tuned/<experiment>_<algo>.yaml, which is "
        "never replaced if it holds another study's export); a file named here is replaced",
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
    return parser


def _check_min(name: str, value: float | None, low: float) -> None:
    if value is not None and value < low:
        kind = "a number" if isinstance(value, float) else "an integer"
        raise ConfigError(f"{name} must be {kind} >= {low:g}, got {value:g}")


def settings_from_args(args: argparse.Namespace, argv: Sequence[str]) -> TuneSettings:
    """Validate the command line into :class:`TuneSettings`.

    :raises ConfigError: on any bad value, an unreadable or invalid experiment, an unsupported storage
    """
    algo = args.algo.strip().lower()
    if algo not in ALGORITHMS:
        raise ConfigError(
            f"unknown algorithm {args.algo!r}{closest(algo, ALGORITHMS)}; accepted: " + ", ".join(ALGORITHMS)
        )
    if args.pruner not in PRUNERS:
        raise ConfigError(
            f"unknown pruner {args.pruner!r}{closest(args.pruner, PRUNERS)}; accepted: " + ", ".join(PRUNERS)
        )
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

    data = load_yaml(args.config)
    data.pop("agents", None)  # derived from algo, seed and hyperparams, which tuning changes
    data["algo"] = algo
    if args.seed is not None:
        data["seed"] = args.seed
    if args.episodes is not None:
        data["episodes"], data["timesteps"] = args.episodes, None
    if args.timesteps is not None:
        data["timesteps"], data["episodes"] = args.timesteps, None
    exp = build_experiment(data)
    if not args.report:
        from ind_sb3.training import check_buildable

        # A trial builds ind_sb3's defaults with the sampled values (validated as sampled), never the YAML's own
        # hyperparams or extractor: check that the env builds and that those models fit its observation.
        check_buildable(dataclasses.replace(exp, hyperparams={}, extractor={}))
    if args.evals > _budget(exp):
        raise ConfigError(
            f"--evals ({args.evals}) exceeds the per-trial budget ({_budget(exp)}); "
            "give fewer evaluations or a larger --episodes / --timesteps"
        )
    evaluation_seeds(args.eval_seed, args.eval_episodes)  # rejects more episodes than a seed's block holds

    study = args.study or f"{exp.name}-{algo}" + ("-per-agent" if args.per_agent else "")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", study):
        raise ConfigError(f"study name {study!r} must be letters, digits, '.', '_' or '-' (it names files)")
    storage = args.storage or str(Path("tuning") / "studies" / f"{study}.log")
    storage_kind(storage)
    suffix = "_per_agent" if args.per_agent else ""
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
        out=args.out or str(Path("tuning") / "studies" / study),
        export=args.export or str(Path("experiments") / "tuned" / f"{exp.name}_{algo}{suffix}.yaml"),
        replace_export=args.force or args.export is not None,
        heartbeat=args.heartbeat,
        grace_period=grace_period,
        max_retry=args.max_retry,
        command=shlex.join(["python", "-m", "ind_sb3.tune", *argv]),
    )


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a bad command line already reported in one line
        return int(exc.code or 0)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        settings = settings_from_args(args, argv)
        if args.report and storage_kind(settings.storage) == "journal" and not Path(settings.storage).exists():
            raise ConfigError(f"no study {settings.study!r}: journal file {settings.storage!r} does not exist")
        storage = open_storage(settings)
        if args.report:
            try:
                study = optuna.load_study(study_name=settings.study, storage=storage)
            except KeyError:
                raise ConfigError(f"no study {settings.study!r} in {_shown_url(settings.storage)}") from None
        else:
            study = create_or_load_study(settings, storage)
        check_export_target(study, settings)  # before any trial runs, not after hours of tuning
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    failed_workers = 0
    interrupted = False
    if not args.report:
        for number in release_dead_trials(study, settings):
            print(f"trial {number}: its worker died; failed and re-enqueued", file=sys.stderr)
        used = budget_used(study)
        print(
            f"study {settings.study!r} on {_shown_url(settings.storage)}: {used} of {settings.trials} trials "
            f"finished or running; {settings.workers} worker(s), {settings.algo} for every agent"
            + (", one set per agent" if settings.per_agent else ""),
            file=sys.stderr,
        )
        try:
            if used < settings.trials and args.ray is not None:
                failed_workers = run_ray_workers(settings, len(study.trials), settings.trials - used, args.ray)
            elif used < settings.trials:
                failed_workers = run_workers(settings, existing=len(study.trials), remaining=settings.trials - used)
        except KeyboardInterrupt:
            interrupted = True
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        study = optuna.load_study(study_name=settings.study, storage=storage)

    written = write_report(study, Path(settings.out))
    try:
        exported = export_best(study, settings)
    except ConfigError as exc:  # another study's export appeared while the trials ran
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_summary(study, settings, budget=None if args.report else settings.trials)
    print("wrote:")
    for path in [*written, *([exported] if exported else [])]:
        print(f"  {path}")
    if exported is None:
        print("no completed trial yet: nothing exported")
    if failed_workers:
        print(f"error: {failed_workers} worker process(es) failed (see their messages above)", file=sys.stderr)
        return 1
    return 130 if interrupted else 0


if __name__ == "__main__":
    raise SystemExit(main())
