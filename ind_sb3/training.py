"""Training: an experiment config in, trained models and per-episode records out."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger, configure

from ind_sb3.agents import build_model
from ind_sb3.config import ExperimentConfig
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
