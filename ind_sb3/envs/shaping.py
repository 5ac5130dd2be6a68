"""Training-only reward shaping as a layer: a PettingZoo parallel wrapper that adds each agent's training reward to
its info, beside the env's own reward, which episode records, scores and boards always use.

The shaping is the experiment's ``crash_penalty``, ``ttc_penalty`` and ``ttc_threshold``
(:meth:`TrainingReward.of`); ``build_training_env`` puts :class:`TrainingRewardWrapper` around a training env (behind
its rules, :mod:`ind_sb3.envs.rules`) when any penalty is on, and the learners learn from
``info[TRAINING_REWARD]`` where it is there (:class:`ind_sb3.learners.coordinator.Coordinator`,
:mod:`ind_sb3.learners.shared`). Evaluation envs never have it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from pettingzoo.utils import BaseParallelWrapper

from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env, time_to_collision

__all__ = ["TRAINING_REWARD", "TrainingReward", "TrainingRewardWrapper", "build_training_env", "training_reward"]

#: The info key of an agent's training reward.
TRAINING_REWARD = "training_reward"


@dataclasses.dataclass(frozen=True)
class TrainingReward:
    """The reward a model learns from: the env's, minus the experiment's training-only penalties.

    The env's normalised reward barely marks a crash (on highway-v0 the crash step still earns its speed term,
    and the lost remainder of the episode is all that is lost): ``crash_penalty`` gives every crash a cost of its
    own, late in an episode too. ``ttc_penalty`` charges close calls: on any other step that ends with the
    agent's time to collision with the vehicle or object ahead of or behind it in its lane
    (:func:`~ind_sb3.envs.multi_agent.time_to_collision`) below ``ttc_threshold`` seconds, ``ttc_penalty * (1 -
    ttc / ttc_threshold)``. Episode records, scores and boards always use the env's own reward.
    """

    crash_penalty: float = 0.0
    ttc_penalty: float = 0.0
    ttc_threshold: float = 2.0

    @classmethod
    def of(cls, exp: Any) -> TrainingReward:
        """The shaping of an :class:`~ind_sb3.config.ExperimentConfig`."""
        return cls(exp.crash_penalty, exp.ttc_penalty, exp.ttc_threshold)

    @property
    def any(self) -> bool:
        """Whether it changes any reward."""
        return bool(self.crash_penalty or self.ttc_penalty)

    def __call__(self, env: Any, agent: str, reward: float, info: Mapping[str, Any]) -> float:
        """``agent``'s training reward for the step ``env`` just took (``reward`` and ``info`` its env's)."""
        if info.get("crashed"):
            return reward - self.crash_penalty if self.crash_penalty else reward
        if self.ttc_penalty:
            vehicle = env.core.controlled_vehicles[env.possible_agents.index(agent)]
            ttc = time_to_collision(env.core, vehicle)
            if ttc < self.ttc_threshold:
                return reward - self.ttc_penalty * (1.0 - ttc / self.ttc_threshold)
        return reward


class TrainingRewardWrapper(BaseParallelWrapper):
    """Adds ``info[TRAINING_REWARD]``, the :class:`TrainingReward` of the step, to every agent's step info; the
    rewards it returns are the env's. Everything else is the env's.

    :param env: the env (with its rules, if any)
    :param shaping: the penalties
    """

    def __init__(self, env: Any, shaping: TrainingReward) -> None:
        super().__init__(env)
        self.shaping = shaping

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        shaped = {
            agent: {**infos[agent], TRAINING_REWARD: self.shaping(self.env, agent, reward, infos[agent])}
            for agent, reward in rewards.items()
        }
        return observations, rewards, terminations, truncations, {**infos, **shaped}


def training_reward(reward: float, info: Mapping[str, Any]) -> float:
    """What a model learns from for a step: ``info[TRAINING_REWARD]`` where a shaping layer put it, else the env's
    reward."""
    return float(info.get(TRAINING_REWARD, reward))


def build_training_env(
    env_id: str, config: Mapping[str, Any], shaping: TrainingReward, fast_observation: bool = True
) -> HighwayMultiAgentEnv:
    """A training env: the env of the config behind its rules (:func:`~ind_sb3.envs.multi_agent.build_env`), and
    behind the shaping when any penalty is on."""
    env = build_env(env_id, config, fast_observation=fast_observation)
    return TrainingRewardWrapper(env, shaping) if shaping.any else env
