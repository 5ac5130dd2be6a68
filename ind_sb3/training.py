"""Training: an experiment config in, trained models and per-episode records out."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger, configure

from ind_sb3.agents import build_model
from ind_sb3.config import ExperimentConfig
from ind_sb3.coordinator import AgentVecEnv, Coordinator, EpisodeCallback, Progress
from ind_sb3.env import HighwayMultiAgentEnv
from ind_sb3.metrics import EpisodeRecord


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
