"""Training: an experiment config in, trained models and per-episode records out."""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from ind_sb3.config import ConfigError, ExperimentConfig, load_yaml
from ind_sb3.envs.curriculum import traffic_at
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env, max_episode_steps
from ind_sb3.envs.scenarios import scenario_name
from ind_sb3.envs.shaping import TrainingReward, build_training_env
from ind_sb3.experiment import agent_settings, experiment_record
from ind_sb3.features import EXTRACTOR_DEFAULTS, KinematicsCNN
from ind_sb3.learners.agents import accepted_hyperparams, build_model, model_kwargs, set_logger
from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.learners.checkpoint import (
    RESUME_HASH,
    default_checkpoint_every,
    latest_checkpoint,
    load_checkpoint,
    read_run_record,
    write_checkpoint,
    write_run_record,
)
from ind_sb3.learners.coordinator import (
    AgentVecEnv,
    CheckpointCallback,
    Coordinator,
    EpisodeCallback,
    Progress,
    Snapshot,
    TrainResult,
    restore_random_state,
)
from ind_sb3.learners.shared import SharedLearners, shared_config, shared_title
from ind_sb3.results.hashes import config_hash, resume_hash
from ind_sb3.results.metrics import EpisodeRecord
from ind_sb3.results.run_folder import RunFolder, finished_summary
from ind_sb3.results.run_paths import CheckpointPaths, RunPaths

#: Why parameter sharing refuses a curriculum.
CURRICULUM_NOT_SHARED = (
    "curriculum: not with parameter sharing (--shared, ps-<algo>): it trains on SuperSuit's copies of the env, which "
    "a phase does not reach; train independent learners, or drop the curriculum"
)
#: Why parameter sharing refuses per-agent settings.
PER_AGENT_NOT_SHARED = (
    "per_agent: not with parameter sharing (--shared, ps-<algo>): its agents share one model, one set of "
    "settings; train independent learners, or drop per_agent"
)


def _refuse_for_sharing(exp: ExperimentConfig, shared: bool) -> None:
    """What parameter sharing cannot train, in one line: a curriculum, per-agent settings."""
    if shared and exp.curriculum:
        raise ConfigError(CURRICULUM_NOT_SHARED)
    if shared and exp.per_agent:
        raise ConfigError(PER_AGENT_NOT_SHARED)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().strip("'\"")
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


class _SpacesVecEnv(VecEnv):
    """A VecEnv that has spaces and nothing else: enough for an SB3 constructor, never stepped."""

    render_mode = None

    def __init__(self, n_envs: int, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        super().__init__(n_envs, observation_space, action_space)

    def reset(self) -> Any:
        raise RuntimeError("a probe VecEnv is never stepped")

    def step_async(self, actions: np.ndarray) -> None:
        raise RuntimeError("a probe VecEnv is never stepped")

    def step_wait(self) -> Any:
        raise RuntimeError("a probe VecEnv is never stepped")

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name, None)] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        pass

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


def _check_extractor_fits(exp: ExperimentConfig, observation_space: spaces.Box) -> None:
    import torch as th

    extractor = {**EXTRACTOR_DEFAULTS, **exp.extractor}
    vehicles, features = observation_space.shape
    kernel = extractor["kernel_size"]
    shape = f"{vehicles} x {features} (vehicles x features)"
    if kernel > min(vehicles, features):
        if "kernel_size" in exp.extractor and min(vehicles, features) >= 1:
            raise ConfigError(
                f"extractor.kernel_size={kernel} is larger than the observation, {shape}: give "
                f"extractor.kernel_size <= {min(vehicles, features)}, or observe more vehicles "
                "(env.observation.vehicles_count) or features (env.observation.features)"
            )
        if vehicles < kernel:
            culprit = f"env.observation.vehicles_count={vehicles}"
            fix = f"observe at least {kernel} vehicles"
        else:
            culprit = f"env.observation.features ({features} features)"
            fix = f"observe at least {kernel} features"
        if min(vehicles, features) >= 1:
            fix += f", or set extractor.kernel_size <= {min(vehicles, features)}"
        raise ConfigError(
            f"{culprit} makes the observation {shape}, smaller than the CNN's {kernel} x {kernel} kernel: {fix}"
        )
    try:
        cnn = KinematicsCNN(observation_space, **extractor)
        with th.no_grad():
            cnn(th.zeros((1, *observation_space.shape)))
    except Exception as exc:
        given = ", ".join(f"extractor.{k}={v!r}" for k, v in exp.extractor.items()) or "the default extractor"
        raise ConfigError(f"{given}: the CNN cannot be built on the {shape} observation ({_first_line(exc)})") from None


def _check_algo_fits(algo: str, exp: ExperimentConfig, n_envs: int) -> None:
    """The constructor checks SB3 makes (and one it makes only inside ``learn()``), with the key that fails."""
    kwargs = model_kwargs(algo, exp.hyperparams.get(algo), exp.extractor, scenario_name(exp.env_id))
    algorithm, library = ALGORITHMS[algo], accepted_hyperparams(algo)
    if algorithm.on_policy and kwargs.get("normalize_advantage", library.get("normalize_advantage")):
        name = algorithm.sb3_class.__name__
        n_steps = kwargs.get("n_steps", library["n_steps"])
        if n_steps * n_envs < 2:
            raise ConfigError(
                f"{algo}.n_steps={n_steps}: {name} normalises the advantages over each rollout of n_steps x {n_envs} "
                f"env{'s' if n_envs > 1 else ''} = {n_steps * n_envs} step, which needs at least 2; give "
                f"{algo}.n_steps >= 2 (or {algo}.normalize_advantage=false)"
            )
        batch_size = kwargs.get("batch_size", library.get("batch_size"))
        if algorithm.minibatch_advantages and batch_size is not None and batch_size < 2:
            raise ConfigError(
                f"{algo}.batch_size={batch_size}: {name} normalises the advantages over each minibatch, which "
                f"needs at least 2 samples; give {algo}.batch_size >= 2 (or {algo}.normalize_advantage=false)"
            )
    train_freq = kwargs.get("train_freq")
    if n_envs > 1 and isinstance(train_freq, tuple) and train_freq[1] == "episode":
        raise ConfigError(
            f"{algo}.train_freq={list(train_freq)!r}: a shared model steps {n_envs} agents as {n_envs} envs, and "
            "SB3 trains per episode only with one env; give a train_freq in steps"
        )


def check_buildable(exp: ExperimentConfig, shared: bool = False, fast_observation: bool = True) -> None:
    """Build what training builds, once and without training, so that a bad config fails before any file exists.

    Checks in the order training builds them: the env (constructed and reset once), the CNN on the agents'
    observation, then one model per distinct algorithm on a VecEnv of the agents' spaces (and again with each
    ``per_agent`` entry's settings). Costs a fraction of a second (plus torch's one-time start-up, which training
    pays anyway) and leaves the global RNGs as they were.

    :param exp: a validated experiment
    :param shared: check the parameter-sharing model (one env per agent in one VecEnv) instead
    :param fast_observation: the observation training will use
    :raises ConfigError: naming the key group at fault: ``env.``, ``extractor.`` or ``<algo>.`` (after
        ``per_agent.<agent>:`` for an agent's own settings)
    """
    _refuse_for_sharing(exp, shared)
    try:
        env = build_env(exp.env_id, exp.env, fast_observation=fast_observation)
        try:
            env.reset(seed=exp.seed)
            agent = env.possible_agents[0]
            observation_space, action_space = env.observation_space(agent), env.action_space(agent)
            assert isinstance(observation_space, spaces.Box)  # validate_env_config requires Kinematics
        finally:
            env.close()
    except Exception as exc:
        raise ConfigError(
            f"env: highway-env cannot run {exp.env_id} with this env config ({_first_line(exc)})"
        ) from None

    # The experiment's settings, then each agent's own (``per_agent``) as an experiment of their own.
    views = [("", exp)]
    for agent, (hyperparams, extractor) in agent_settings(exp).items():
        if agent in exp.per_agent:
            algo = exp.algo[int(agent.removeprefix("agent_"))]
            view = dataclasses.replace(exp, algo=[algo], hyperparams={algo: hyperparams}, extractor=extractor)
            views.append((f"per_agent.{agent}: ", view))
    for where, view in views:
        try:
            _check_models_build(view, shared, observation_space, action_space)
        except ConfigError as exc:
            raise ConfigError(f"{where}{exc}") from None


def _check_models_build(
    exp: ExperimentConfig, shared: bool, observation_space: spaces.Box, action_space: spaces.Space
) -> None:
    """:func:`check_buildable`'s model checks: the CNN, then one model per distinct algorithm."""
    import torch as th

    n_envs = exp.n_agents if shared else 1
    algos = [exp.algo[0]] if shared else sorted(set(exp.algo))
    with th.random.fork_rng(devices=[]), warnings.catch_warnings():  # weight init draws from torch's global RNG
        warnings.simplefilter("ignore")  # the real build warns (e.g. PPO's truncated minibatch) once, not twice
        _check_extractor_fits(exp, observation_space)
        for algo in algos:
            _check_algo_fits(algo, exp, n_envs)
            vec_env = _SpacesVecEnv(n_envs, observation_space, action_space)
            try:
                build_model(
                    algo,
                    vec_env,
                    seed=None,
                    hyperparams=exp.hyperparams.get(algo),
                    extractor=exp.extractor,
                    scenario=scenario_name(exp.env_id),
                )
            except ConfigError:
                raise
            except Exception as exc:
                raise ConfigError(f"invalid {algo} hyperparameters: {_first_line(exc)}") from None


AgentParams = tuple[Mapping[str, Any], Mapping[str, Any]]
"""One agent's SB3 hyperparameters and extractor kwargs (a tuning trial's, which may differ per agent)."""


def build_models(
    exp: ExperimentConfig,
    env: HighwayMultiAgentEnv,
    log_dir: Callable[[str], Any] | None = None,
    params: Mapping[str, AgentParams] | None = None,
) -> dict[str, BaseAlgorithm]:
    """One SB3 model per agent, agent i seeded with ``exp.seed + i``, built in agent order.

    :param log_dir: agent name -> folder for its SB3 logger (CSV and TensorBoard); None logs nothing
    :param params: agent -> its own hyperparameters and extractor kwargs, instead of the experiment's
        (:func:`~ind_sb3.experiment.agent_settings`: per algorithm, with the experiment's ``per_agent`` entries)
    """
    models = {}
    settings = params if params is not None else agent_settings(exp)
    for i, (agent, algo) in enumerate(zip(env.possible_agents, exp.algo, strict=True)):
        vec_env = AgentVecEnv(env.observation_space(agent), env.action_space(agent))
        hyperparams, extractor = settings[agent]
        model = build_model(
            algo,
            vec_env,
            seed=exp.seed + i,
            hyperparams=hyperparams,
            extractor=extractor,
            scenario=scenario_name(exp.env_id),
        )
        set_logger(model, log_dir, agent)
        models[agent] = model
    return models


class EvaluationSchedule(Protocol):
    """Evaluations during training, at shared-episode boundaries and after the last step: the held-out learning
    curve (:class:`ind_sb3.evaluation.heldout.HeldOutCurve`) and a tuning trial's pruning evaluations
    (:class:`ind_sb3.tuning.objective.TrialEvaluations`).

    At a boundary every model's ``learn()`` waits for its next step, so the models can act (deterministically, in
    an env of the schedule's own) without changing the training. An exception raised by a hook (a pruned trial)
    ends training and propagates from :func:`train`.
    """

    def start(self, models: Mapping[str, Any], algos: Mapping[str, str], episodes_done: int = 0) -> None:
        """Before the first step: agent -> the model training it (one object for all with parameter sharing),
        agent -> algorithm name, and the shared episodes already trained (a resumed run)."""

    def on_episode(self, progress: Progress) -> None:
        """After every shared episode (before the caller's ``on_episode``)."""

    def finish(self, progress: Progress) -> None:
        """After training, with the final models (not after Ctrl-C)."""

    def close(self) -> None:
        """Always, last."""


class IndependentLearners:
    """One model per agent on the experiment's shared env, stepped round-robin by the
    :class:`~ind_sb3.learners.coordinator.Coordinator`; what :func:`train` drives without ``shared``, with the
    methods of :class:`~ind_sb3.learners.shared.SharedLearners` (``build`` or ``restore``, ``learn``, ``close``).

    :param exp: a validated experiment
    :param fast_observation: use the vectorised Kinematics observation (identical values)
    :param params: agent -> its own hyperparameters (see :func:`build_models`)
    """

    def __init__(
        self, exp: ExperimentConfig, fast_observation: bool = True, params: Mapping[str, AgentParams] | None = None
    ) -> None:
        self.exp = exp
        self.params = params
        self.env = build_training_env(exp.env_id, exp.env, TrainingReward.of(exp), fast_observation=fast_observation)
        self.algos = dict(zip(self.env.possible_agents, exp.algo, strict=True))
        self.models: dict[str, BaseAlgorithm] = {}

    def build(self, log_dir: Callable[[str], Any] | None) -> None:
        self.models = build_models(self.exp, self.env, log_dir, self.params)

    def restore(self, checkpoint: Path, log_dir: Callable[[str], Any] | None) -> Snapshot:
        env = self.env
        agent_envs = {a: AgentVecEnv(env.observation_space(a), env.action_space(a)) for a in env.possible_agents}
        snapshot = load_checkpoint(checkpoint, ALGORITHMS, agent_envs, self.algos)
        self.models = dict(snapshot.models)
        for agent, model in self.models.items():
            set_logger(model, log_dir, agent)
        restore_random_state(snapshot.random_state, env, self.models)
        return snapshot

    def learn(
        self,
        on_episode: EpisodeCallback,
        progress: Progress,
        checkpoint: CheckpointCallback | None,
        checkpoint_every: int | None,
        resume: Snapshot | None,
    ) -> Progress:
        coordinator = Coordinator(self.env, self.models, seed=self.exp.seed, algos=self.algos)
        curriculum, task, base = self.exp.curriculum, self.exp.env, self.env.unwrapped
        if curriculum:
            # The traffic of the episode training starts (or resumes) at; after each episode, the next one's.
            base.configure_traffic(traffic_at(curriculum, resume.episodes if resume else progress.episodes, task))
            report = on_episode

            def on_episode(records: list[EpisodeRecord], current: Progress) -> None:
                report(records, current)
                base.configure_traffic(traffic_at(curriculum, current.episodes, task))

        return coordinator.learn(
            episodes=self.exp.episodes,
            timesteps=self.exp.timesteps,
            on_episode=on_episode,
            progress=progress,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            resume=resume,
        )

    def close(self) -> None:
        self.env.close()


def train(
    exp: ExperimentConfig,
    log_dir: Callable[[str], Any] | None = None,
    on_episode: EpisodeCallback | None = None,
    fast_observation: bool = True,
    checkpoint_dir: Path | None = None,
    checkpoint_every: int | None = None,
    resume_from: Path | None = None,
    evaluations: EvaluationSchedule | None = None,
    shared: bool = False,
    params: Mapping[str, AgentParams] | None = None,
    progress: Progress | None = None,
) -> TrainResult:
    """Train the experiment's learners: one model per agent, or with ``shared`` one model for all of them.

    The one training path of ind_sb3: runs (:func:`train_into`), benchmark cells and tuning trials
    (:mod:`ind_sb3.tuning.objective`) all train here, independent or parameter-sharing, with or without checkpoints
    and evaluations.

    :param exp: a validated experiment
    :param log_dir: agent name (``shared`` for the shared model) -> SB3 log folder, or None
    :param on_episode: called with each finished shared episode's records (after the evaluations' hook)
    :param fast_observation: use the vectorised Kinematics observation (identical values)
    :param checkpoint_dir: the run folder to write checkpoints into (see :mod:`ind_sb3.learners.checkpoint`), or None
    :param checkpoint_every: shared episodes between checkpoints
    :param resume_from: a checkpoint folder to continue from (the run computes what the uninterrupted one does)
    :param evaluations: evaluations during training (the training is the same with or without them)
    :param shared: one model for every agent (parameter sharing, ``exp.algo[0]``: :class:`SharedLearners`)
    :param params: agent -> its own hyperparameters and extractor kwargs (independent learners; a tuning trial's)
    :param progress: counters updated in place, so a caller still has them when an exception ends training
    """
    _refuse_for_sharing(exp, shared)
    learners: IndependentLearners | SharedLearners = (
        SharedLearners(exp, fast_observation) if shared else IndependentLearners(exp, fast_observation, params)
    )
    progress = progress if progress is not None else Progress()
    records: list[EpisodeRecord] = []
    try:
        resume = learners.restore(resume_from, log_dir) if resume_from is not None else None
        if resume is None:
            learners.build(log_dir)
        if evaluations is not None:
            evaluations.start(learners.models, learners.algos, resume.episodes if resume is not None else 0)

        def collect(episode_records: list[EpisodeRecord], current: Progress) -> None:
            records.extend(episode_records)
            if evaluations is not None:
                evaluations.on_episode(current)
            if on_episode is not None:
                on_episode(episode_records, current)

        def save(snapshot: Snapshot) -> None:
            assert checkpoint_dir is not None
            write_checkpoint(checkpoint_dir, snapshot)

        checkpointing = checkpoint_dir is not None and bool(checkpoint_every)
        try:
            learners.learn(collect, progress, save if checkpointing else None, checkpoint_every, resume)
            if evaluations is not None:
                evaluations.finish(progress)
        except KeyboardInterrupt:
            return TrainResult(models=learners.models, progress=progress, records=records, interrupted=True)
    finally:
        learners.close()
        if evaluations is not None:
            evaluations.close()
    return TrainResult(models=learners.models, progress=progress, records=records)


class RunEvaluations(Protocol):
    """The evaluations of a run trained into its run folder (the held-out curve:
    :class:`ind_sb3.evaluation.heldout.CurveSettings`), handed to :func:`train_into` by its caller: the learners
    sit below the evaluation and never import it."""

    def record(self) -> Mapping[str, Any]:
        """The settings the run's record keeps, so that a resume continues with them."""

    def schedule(
        self, exp: ExperimentConfig, sink: RunFolder, fast_observation: bool, done: Sequence[int]
    ) -> EvaluationSchedule | None:
        """The run's schedule, its rows into ``sink`` (None: no evaluations); ``done``: the points the folder keeps
        from before a resume."""


def train_into(
    folder: RunFolder,
    exp: ExperimentConfig,
    command: Sequence[str],
    shared: bool = False,
    on_episode: EpisodeCallback | None = None,
    fast_observation: bool = True,
    checkpoint_every: int | None = None,
    resume: bool = False,
    curve: RunEvaluations | None = None,
    on_resume: Callable[[list[EpisodeRecord]], None] | None = None,
) -> tuple[TrainResult, list[Path]]:
    """Train and fill a run folder: config and command first, episodes as they finish, then the results.

    :param folder: a new run folder, or with ``resume`` the unfinished run folder of ``exp``
    :param exp: the experiment, hyperparameters resolved
    :param command: the command line that reruns the run, recorded in ``command.txt``
        (:func:`ind_sb3.results.run_folder.run_command`)
    :param shared: one model shared by all agents (parameter sharing, ``exp.algo[0]``) instead of one per agent
    :param on_episode: called after each shared episode's rows are written
    :param checkpoint_every: shared episodes between checkpoints (None: about every 10% of the budget; 0: none)
    :param resume: continue the run from its latest checkpoint (from the start when it has none yet); the caller
        has checked with :func:`check_resumable` that the folder is an unfinished run of ``exp``
    :param curve: the held-out evaluations into ``evaluations.csv`` (:class:`ind_sb3.evaluation.heldout.CurveSettings`:
        also at 0 episodes and at the end of the budget), recorded for a resume; None: none
    :param on_resume: with ``resume``, called once before training with the episodes kept from before the
        checkpoint (the rows of ``episodes.csv`` the resumed run continues after), e.g. to fill a progress window
    :return: the training result and the files written at the end (models, learning curve)
    """

    def record(records: list[EpisodeRecord], progress: Progress) -> None:
        folder.append_episodes(records)
        if on_episode is not None:
            on_episode(records, progress)

    start = time.perf_counter()
    checkpoint = latest_checkpoint(folder.path) if resume else None
    resumed_from = _checkpoint_episodes(checkpoint)
    earlier = folder.keep_episodes_before(resumed_from) if resume else []
    evaluated = folder.keep_evaluations_upto(resumed_from) if resume else []
    if resume and on_resume is not None:
        on_resume(earlier)
    evaluations = curve.schedule(exp, folder, fast_observation, evaluated) if curve else None
    config = shared_config(exp, exp.algo[0]) if shared else experiment_record(exp)
    if not resume:
        folder.write_start(config, command)
        # What a resume must match (the config hash), the budget, and the curve's settings a resume continues with.
        settings = {"episodes": exp.episodes, "timesteps": exp.timesteps, **(curve.record() if curve else {})}
        write_run_record(folder.path, resume_hash(config), settings)
    if checkpoint_every is None:
        checkpoint_every = default_checkpoint_every(exp.episodes, exp.timesteps, max_episode_steps(exp.env))
    result = train(
        exp,
        log_dir=folder.log_dir,
        on_episode=record,
        fast_observation=fast_observation,
        checkpoint_dir=folder.path if checkpoint_every > 0 else None,
        checkpoint_every=checkpoint_every or None,
        resume_from=checkpoint,
        evaluations=evaluations,
        shared=shared,
    )
    result.records = [*earlier, *result.records]
    title, summary = _run_summary(exp, shared, config)
    if resume:
        summary["resumed_from_episode"] = resumed_from
    wall = result.progress.wall_time_before + time.perf_counter() - start
    written = folder.write_results(result, wall, title, summary)
    return result, written


def _run_summary(exp: ExperimentConfig, shared: bool, config: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """A finished run's title (for its learning curve) and the start of its ``summary.yaml``."""
    if shared:
        title = shared_title(exp)
        summary: dict[str, Any] = {"experiment": exp.name, "policy": ALGORITHMS[exp.algo[0]].shared_method}
    else:
        title = f"{exp.name}: {exp.n_agents} agents ({','.join(exp.algo)}), {exp.env_id}, seed {exp.seed}"
        summary = {"experiment": exp.name}
    summary["config_hash"] = config_hash(config)
    return title, summary


def _checkpoint_episodes(checkpoint: Path | None) -> int:
    if checkpoint is None:
        return 0
    manifest = yaml.safe_load(CheckpointPaths(checkpoint).manifest.read_text())
    return int(manifest["episodes"])


def check_resumable(run_dir: str | Path) -> tuple[dict[str, Any], bool]:
    """Check that ``run_dir`` is an unfinished run that ``--resume`` can continue; return its config and whether
    it is a parameter-sharing run.

    :raises ConfigError: for a folder that is not a run, a finished run, or a run whose ``config.yaml`` was edited
    """
    path = Path(run_dir)
    paths = RunPaths(path)
    if not paths.config.is_file():
        raise ConfigError(f"--resume {str(run_dir)!r}: not a run folder (no config.yaml); give a folder under runs/")
    summary = finished_summary(path)
    if summary is not None:
        raise ConfigError(
            f"--resume {str(run_dir)!r}: the run is finished ({summary.get('episodes')} episodes); "
            "nothing to resume (start a new run instead)"
        )
    config = load_yaml(paths.config)
    shared = bool(config.get("shared"))
    record = read_run_record(path)
    if record is None and not shared:  # parameter-sharing runs of earlier versions had no record: they restart
        raise ConfigError(
            f"--resume {str(run_dir)!r}: the run has no checkpoint record (written by an ind_sb3 without "
            "checkpoints); rerun it"
        )
    if record is not None and record.get(RESUME_HASH) != resume_hash(config):
        raise ConfigError(
            f"--resume {str(run_dir)!r}: config.yaml was edited since the run started; a resumed run must continue "
            "the same experiment (restore config.yaml, or start a new run with --config)"
        )
    return config, shared
