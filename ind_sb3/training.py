"""Training: an experiment config in, trained models and per-episode records out."""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.vec_env import VecEnv

from ind_sb3.agents import build_model, model_kwargs
from ind_sb3.config import ConfigError, ExperimentConfig
from ind_sb3.coordinator import AgentVecEnv, Coordinator, EpisodeCallback, Progress
from ind_sb3.env import HighwayMultiAgentEnv
from ind_sb3.metrics import EpisodeRecord
from ind_sb3.run_folder import RunFolder, config_hash


@dataclasses.dataclass
class TrainResult:
    models: dict[str, BaseAlgorithm]
    progress: Progress
    records: list[EpisodeRecord]
    interrupted: bool = False
    """True when Ctrl-C ended training early: the models are those trained so far."""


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

    from ind_sb3.features import EXTRACTOR_DEFAULTS, KinematicsCNN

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
    kwargs = model_kwargs(algo, exp.hyperparams.get(algo), exp.extractor)
    if algo == "ppo" and kwargs.get("normalize_advantage", True):
        n_steps, batch_size = kwargs["n_steps"], kwargs["batch_size"]
        if n_steps * n_envs < 2:
            raise ConfigError(
                f"ppo.n_steps={n_steps}: PPO normalises the advantages over each rollout of n_steps x {n_envs} "
                f"env{'s' if n_envs > 1 else ''} = {n_steps * n_envs} step, which needs at least 2; give "
                "ppo.n_steps >= 2 (or ppo.normalize_advantage=false)"
            )
        if batch_size < 2:
            raise ConfigError(
                f"ppo.batch_size={batch_size}: PPO normalises the advantages over each minibatch, which needs "
                "at least 2 samples; give ppo.batch_size >= 2 (or ppo.normalize_advantage=false)"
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
    observation, then one model per distinct algorithm on a VecEnv of the agents' spaces. Costs a fraction of a
    second (plus torch's one-time start-up, which training pays anyway) and leaves the global RNGs as they were.

    :param exp: a validated experiment
    :param shared: check the parameter-sharing model (one env per agent in one VecEnv) instead
    :param fast_observation: the observation training will use
    :raises ConfigError: naming the key group at fault: ``env.``, ``extractor.`` or ``<algo>.``
    """
    import torch as th

    try:
        env = HighwayMultiAgentEnv(exp.env_id, exp.env, fast_observation=fast_observation)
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

    n_envs = exp.n_agents if shared else 1
    algos = [exp.algo[0]] if shared else sorted(set(exp.algo))
    with th.random.fork_rng(devices=[]), warnings.catch_warnings():  # weight init draws from torch's global RNG
        warnings.simplefilter("ignore")  # the real build warns (e.g. PPO's truncated minibatch) once, not twice
        _check_extractor_fits(exp, observation_space)
        for algo in algos:
            _check_algo_fits(algo, exp, n_envs)
            vec_env = _SpacesVecEnv(n_envs, observation_space, action_space)
            try:
                build_model(algo, vec_env, seed=None, hyperparams=exp.hyperparams.get(algo), extractor=exp.extractor)
            except ConfigError:
                raise
            except Exception as exc:
                raise ConfigError(f"invalid {algo} hyperparameters: {_first_line(exc)}") from None


def build_models(
    exp: ExperimentConfig, env: HighwayMultiAgentEnv, log_dir: Callable[[str], Any] | None = None
) -> dict[str, BaseAlgorithm]:
    """One SB3 model per agent, agent i seeded with ``exp.seed + i``, built in agent order.

    :param log_dir: agent name -> folder for its SB3 logger (CSV and TensorBoard); None logs nothing
    """
    models = {}
    for i, (agent, algo) in enumerate(zip(env.possible_agents, exp.algo, strict=True)):
        vec_env = AgentVecEnv(env.observation_space(agent), env.action_space(agent))
        model = build_model(
            algo, vec_env, seed=exp.seed + i, hyperparams=exp.hyperparams.get(algo), extractor=exp.extractor
        )
        if log_dir is None:
            model.set_logger(Logger(folder=None, output_formats=[]))
        else:
            model.set_logger(configure(str(log_dir(agent)), ["csv", "tensorboard"]))
        models[agent] = model
    return models


def train(
    exp: ExperimentConfig,
    log_dir: Callable[[str], Any] | None = None,
    on_episode: EpisodeCallback | None = None,
    fast_observation: bool = True,
) -> TrainResult:
    """Train one model per agent on the experiment's shared env.

    :param exp: a validated experiment
    :param log_dir: agent name -> SB3 log folder, or None
    :param on_episode: called with each finished shared episode's records
    :param fast_observation: use the vectorised Kinematics observation (identical values)
    """
    env = HighwayMultiAgentEnv(exp.env_id, exp.env, fast_observation=fast_observation)
    try:
        models = build_models(exp, env, log_dir)
        algos = dict(zip(env.possible_agents, exp.algo, strict=True))
        records: list[EpisodeRecord] = []

        def collect(episode_records: list[EpisodeRecord], progress: Progress) -> None:
            records.extend(episode_records)
            if on_episode is not None:
                on_episode(episode_records, progress)

        coordinator = Coordinator(env, models, seed=exp.seed, algos=algos)
        last = Progress()
        try:
            last = coordinator.learn(episodes=exp.episodes, timesteps=exp.timesteps, on_episode=collect, progress=last)
        except KeyboardInterrupt:
            return TrainResult(models=models, progress=last, records=records, interrupted=True)
    finally:
        env.close()
    return TrainResult(models=models, progress=last, records=records)


def train_into(
    folder: RunFolder,
    exp: ExperimentConfig,
    argv: Sequence[str],
    shared: bool = False,
    on_episode: EpisodeCallback | None = None,
    fast_observation: bool = True,
) -> tuple[TrainResult, list[Path]]:
    """Train and fill a run folder: config and command first, episodes as they finish, then the results.

    :param folder: a new run folder
    :param exp: the experiment, hyperparameters resolved
    :param argv: the command line, recorded in ``command.txt``
    :param shared: one model shared by all agents (parameter sharing, ``exp.algo[0]``) instead of one per agent
    :param on_episode: called after each shared episode's rows are written
    :return: the training result and the files written at the end (models, learning curve)
    """

    def record(records: list[EpisodeRecord], progress: Progress) -> None:
        if not shared:  # the shared trainer appends its own rows
            folder.append_episodes(records)
        if on_episode is not None:
            on_episode(records, progress)

    start = time.perf_counter()
    if shared:
        from ind_sb3.shared import train_shared

        result = train_shared(
            exp, exp.algo[0], folder=folder, on_episode=record, argv=argv, fast_observation=fast_observation
        )
        curve = folder.path / "learning_curve.png"
        return result, [*sorted(folder.path.glob("models/*.zip")), *([curve] if curve.exists() else [])]
    folder.write_start(exp.to_dict(), list(argv))
    result = train(exp, log_dir=folder.log_dir, on_episode=record, fast_observation=fast_observation)
    title = f"{exp.name}: {exp.n_agents} agents ({','.join(exp.algo)}), {exp.env_id}, seed {exp.seed}"
    written = folder.write_results(
        result, time.perf_counter() - start, title, {"experiment": exp.name, "config_hash": config_hash(exp.to_dict())}
    )
    return result, written
