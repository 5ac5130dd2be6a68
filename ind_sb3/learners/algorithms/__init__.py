"""The algorithm registry: every Stable-Baselines3 (or sb3-contrib) algorithm ind_sb3 trains, one entry each.

An entry holds the SB3 class, the default hyperparameters (``<name>.yml`` beside this module: a ``default``
section and optional per-scenario sections, as rl-baselines3-zoo's ``hyperparams/<algo>.yml``), the Optuna search
space and the raw point of the defaults in it (:mod:`ind_sb3.learners.algorithms.spaces`), and the method names its
learners get on the boards: ``i<name>`` for independent learners (one model per agent), ``ps-<name>`` for
parameter sharing (one model for all agents), and the action spaces it takes (:data:`ACTION_SPACES`: DQN and QR-DQN
discrete ones, SAC, TD3 and DDPG continuous ones, the actor-critic on-policy algorithms both).

Adding an SB3 algorithm is one entry in :data:`ALGORITHMS`, its ``<name>.yml`` and its search space; the
coordinator drives any SB3 algorithm through its own ``learn()``, and the run, benchmark, evaluate and tune
commands take their algorithm and method names from here.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from sb3_contrib import QRDQN, TRPO, RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3 import A2C, DDPG, DQN, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from ind_sb3.config import ConfigError
from ind_sb3.learners.algorithms import spaces

__all__ = [
    "ACTION_SPACES",
    "ALGORITHMS",
    "UNFIT",
    "Algorithm",
    "algorithms_for",
    "check_action_space",
    "independent_methods",
    "learner_method",
    "refuse_unfit",
    "shared_methods",
]

_HERE = Path(__file__).resolve().parent

#: The kinds of action space an algorithm may take: ``discrete`` (gymnasium ``Discrete``: highway-env's
#: ``DiscreteMetaAction``, ``DiscreteAction``) and ``continuous`` (``Box``: ``ContinuousAction``).
ACTION_SPACES = ("discrete", "continuous")


@functools.cache
def _defaults_file(name: str) -> dict[str, dict[str, Any]]:
    data = yaml.safe_load((_HERE / f"{name}.yml").read_text())
    assert isinstance(data, dict) and isinstance(data.get("default"), dict), f"{name}.yml needs a default section"
    return data


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """One SB3 algorithm as ind_sb3 uses it."""

    name: str
    """Registry key, as written in experiment YAMLs (``algo: dqn``) and ``--set dqn.<key>=...``."""
    sb3_class: type[BaseAlgorithm]
    """The Stable-Baselines3 class, used as it is."""
    space: spaces.Space
    """Optuna search space: samples raw values, returns ``(SB3 kwargs, extractor kwargs)``."""
    default_point: Mapping[str, Any]
    """The space's raw values that give :meth:`defaults` and the paper's CNN (a new study's first trial)."""
    policy: str = "MlpPolicy"
    """The policy alias the class is built with (RecurrentPPO's LSTM policy is ``MlpLstmPolicy``)."""
    minibatch_advantages: bool = False
    """Whether the policy loss normalises the advantages over each minibatch of ``batch_size`` (PPO's clipped
    loss), rather than over the whole rollout (A2C, TRPO) or not at all."""
    action_spaces: tuple[str, ...] = ("discrete",)
    """The kinds of action space (:data:`ACTION_SPACES`) the library's class takes."""

    def load(self, path: str | Path, **kwargs: Any) -> BaseAlgorithm:
        """The library's own ``load`` of a saved model of this algorithm (``kwargs`` passed on).

        A DQN saved with n-step returns (``n_steps > 1``) makes SB3 warn on load that ``n_steps`` "is ignored"
        because the saved ``replay_buffer_class`` (``NStepReplayBuffer``) is passed back: the saved
        ``replay_buffer_kwargs`` already hold ``n_steps`` and ``gamma``, so the loaded model (and its buffer, on
        ``--resume``) computes the same n-step returns (``tests/test_checkpoint.py`` checks it bit for bit). That
        one warning is silenced here; every other one passes.
        """
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored because a custom `replay_buffer")
            return self.sb3_class.load(path, **kwargs)

    @property
    def on_policy(self) -> bool:
        """Whether the algorithm learns from rollouts of ``n_steps`` (SB3's ``OnPolicyAlgorithm``), not a replay."""
        return issubclass(self.sb3_class, OnPolicyAlgorithm)

    @property
    def recurrent(self) -> bool:
        """Whether its policy keeps a hidden state across steps (an LSTM), which acting must carry and reset."""
        return issubclass(self.sb3_class.policy_aliases[self.policy], RecurrentActorCriticPolicy)

    @property
    def discrete(self) -> bool:
        """Whether it takes discrete actions (``DiscreteMetaAction``, ``DiscreteAction``)."""
        return "discrete" in self.action_spaces

    @property
    def continuous(self) -> bool:
        """Whether it takes continuous actions (``ContinuousAction``)."""
        return "continuous" in self.action_spaces

    @property
    def independent_method(self) -> str:
        """Board name of independent learners of this algorithm (``idqn``)."""
        return f"i{self.name}"

    @property
    def shared_method(self) -> str:
        """Board name of the parameter-sharing baseline of this algorithm (``ps-dqn``)."""
        return f"ps-{self.name}"

    def defaults(self, scenario: str | None = None) -> dict[str, Any]:
        """ind_sb3's default SB3 kwargs: the ``default`` section, with the scenario's section merged over it."""
        data = _defaults_file(self.name)
        return {**data["default"], **(data.get(scenario or "") or {})}


_BOTH = ("discrete", "continuous")
_CONTINUOUS = ("continuous",)

#: name -> algorithm.
ALGORITHMS: dict[str, Algorithm] = {
    "dqn": Algorithm("dqn", DQN, spaces.sample_dqn, spaces.DQN_DEFAULT_POINT),
    "ppo": Algorithm(
        "ppo", PPO, spaces.sample_ppo, spaces.PPO_DEFAULT_POINT, minibatch_advantages=True, action_spaces=_BOTH
    ),
    "qrdqn": Algorithm("qrdqn", QRDQN, spaces.sample_qrdqn, spaces.QRDQN_DEFAULT_POINT),
    "a2c": Algorithm("a2c", A2C, spaces.sample_a2c, spaces.A2C_DEFAULT_POINT, action_spaces=_BOTH),
    "trpo": Algorithm("trpo", TRPO, spaces.sample_trpo, spaces.TRPO_DEFAULT_POINT, action_spaces=_BOTH),
    "recurrentppo": Algorithm(
        "recurrentppo",
        RecurrentPPO,
        spaces.sample_recurrentppo,
        spaces.RECURRENTPPO_DEFAULT_POINT,
        policy="MlpLstmPolicy",
        minibatch_advantages=True,
        action_spaces=_BOTH,
    ),
    "sac": Algorithm("sac", SAC, spaces.sample_sac, spaces.SAC_DEFAULT_POINT, action_spaces=_CONTINUOUS),
    "td3": Algorithm("td3", TD3, spaces.sample_td3, spaces.TD3_DEFAULT_POINT, action_spaces=_CONTINUOUS),
    "ddpg": Algorithm("ddpg", DDPG, spaces.sample_ddpg, spaces.DDPG_DEFAULT_POINT, action_spaces=_CONTINUOUS),
}


#: Algorithms of Stable-Baselines3 and sb3-contrib that ind_sb3 does not train, by algorithm and parameter-sharing
#: board name (``ps-<name>``; ``i<name>`` reads its algorithm's): why, and what to use instead, in the one line
#: that refuses the name (:func:`refuse_unfit`).
UNFIT: dict[str, str] = {
    "ars": (
        "sb3-contrib's ARS resets its env before scoring each perturbed policy, which one agent cannot do to a "
        "shared road (the other agents' episodes go on), and its policy takes no features extractor (not the "
        "paper's CNN); use ppo or trpo (on-policy, discrete or continuous actions)"
    ),
    "ps-ars": (
        "sb3-contrib's ARS policy takes no features extractor (not the paper's CNN), and between two steps its "
        "state (the perturbations, the candidates' returns so far) is in its update loop, not in the "
        "collect_rollouts a checkpoint resumes; use ps-ppo or ps-trpo"
    ),
}


def refuse_unfit(name: str) -> None:
    """Refuse, in one line, a name of :data:`UNFIT` (``ars``, ``ps-ars``) or an independent board name of one
    (``iars``).

    :raises ConfigError: saying why it is not registered and what to use instead; nothing for other names
    """
    reason = UNFIT.get(name) or (UNFIT.get(name[1:]) if name.startswith("i") else None)
    if reason is not None:
        raise ConfigError(f"{name} is not registered: {reason}")


def algorithms_for(action_space: str) -> list[str]:
    """The registered algorithms that take ``action_space`` (a kind of :data:`ACTION_SPACES`), in registry order."""
    return [name for name, algo in ALGORITHMS.items() if action_space in algo.action_spaces]


def check_action_space(algo: str, action_space: str, where: str) -> None:
    """Refuse an algorithm that does not take the experiment's kind of action space, in one line.

    :param algo: a key of :data:`ALGORITHMS`
    :param action_space: ``discrete`` or ``continuous`` (:func:`ind_sb3.envs.scenarios.action_space_kind`)
    :param where: what sets the actions, for the message (e.g. ``racetrack-v0's action.type 'ContinuousAction'``)
    :raises ConfigError: naming the kinds the algorithm takes and the algorithms that take this one
    """
    takes = ALGORITHMS[algo].action_spaces
    if action_space not in takes:
        raise ConfigError(
            f"{algo} takes {' and '.join(takes)} actions, but {where} gives {action_space} ones; accepted there: "
            + ", ".join(algorithms_for(action_space))
        )


def independent_methods() -> dict[str, str]:
    """Board method name of independent learners -> algorithm (``{"idqn": "dqn", ...}``)."""
    return {algo.independent_method: name for name, algo in ALGORITHMS.items()}


def shared_methods() -> dict[str, str]:
    """Board method name of parameter sharing -> algorithm (``{"ps-dqn": "dqn", ...}``)."""
    return {algo.shared_method: name for name, algo in ALGORITHMS.items()}


def learner_method(algos: Sequence[str]) -> str:
    """Board name of independent learners with these per-agent algorithms: ``idqn``, or ``dqn-ppo-dqn``."""
    if len(set(algos)) == 1:
        return ALGORITHMS[algos[0]].independent_method
    return "-".join(algos)
