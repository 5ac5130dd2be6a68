"""The policies an evaluation drives: each agent's own SB3 model, and the baselines (:data:`BASELINES`).

A baseline is one entry in :data:`BASELINES` (name -> factory of a seeded policy); each scenario lists the ones
that apply to it (:attr:`ind_sb3.envs.scenarios.base.Scenario.baselines`, without the meta-action ones,
:data:`META_ACTION_BASELINES`, where the action type has no meta-actions: :func:`applicable_baselines`), and
:func:`check_baseline` refuses the others in one line. Actions are ints for discrete action spaces and arrays for
continuous (Box) ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
from gymnasium import spaces

from ind_sb3.config import ConfigError, closest
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.envs.scenarios import scenario_class
from ind_sb3.learners.coordinator import env_action


class Policy(Protocol):
    """Chooses every driving agent's action; ``reset`` is called after each env reset."""

    name: str

    def reset(self, env: HighwayMultiAgentEnv) -> None: ...

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, Any]: ...


class ModelPolicy:
    """Each agent's own SB3 model, acting deterministically (greedy Q for DQN, the policy's mode for PPO, the
    actor's action for SAC, TD3 and DDPG): an int on a discrete action space, an array on a continuous one.

    A recurrent policy (RecurrentPPO's LSTM) carries its state per agent from step to step, from zeros at each
    reset; SB3's other policies return no state, and act as before.

    :param models: agent -> SB3 model (several agents may share one model: parameter sharing)
    :param name: leaderboard name
    """

    def __init__(self, models: Mapping[str, Any], name: str) -> None:
        self.models = dict(models)
        self.name = name
        self._states: dict[str, Any] = {}

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        self._states = {}

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, Any]:
        actions = {}
        for agent, obs in observations.items():
            model = self.models[agent]
            episode_start = np.array([agent not in self._states])
            action, self._states[agent] = model.predict(
                obs[None], state=self._states.get(agent), episode_start=episode_start, deterministic=True
            )
            actions[agent] = env_action(model.action_space, action)
        return actions


class ConstantPolicy:
    """Every agent always takes the same meta-action (IDLE keeps lane and speed, SLOWER brakes)."""

    def __init__(self, action_name: str) -> None:
        self.action_name = action_name
        self.name = action_name.lower()

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        pass

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        index = env.core.action_type.agents_action_types[0].actions_indexes[self.action_name]
        return dict.fromkeys(observations, int(index))


class RandomPolicy:
    """Uniformly random actions from a seeded generator: a discrete action, or a point of the continuous action
    Box (uniform on each dimension between its bounds)."""

    name = "random"

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        pass

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, Any]:
        space = env.action_space(env.possible_agents[0])
        if isinstance(space, spaces.Box):
            return {agent: self.rng.uniform(space.low, space.high).astype(space.dtype) for agent in observations}
        assert isinstance(space, spaces.Discrete)
        n_actions = int(space.n)
        return {agent: int(self.rng.integers(n_actions)) for agent in observations}


class IDMPolicy:
    """highway-env's rule-based driver: IDM (longitudinal) + MOBIL (lane changes) drives every controlled vehicle.

    At each reset every controlled vehicle is replaced by the scenario's rule-based vehicle in the same state
    (:meth:`ind_sb3.envs.scenarios.base.Scenario.rule_based_vehicle`; on highway, ``IDMVehicle`` with the top speed of
    the discrete meta-actions, the reward's full speed, as its desired speed); it then drives itself inside the
    simulation and the actions passed to it are ignored.
    """

    name = "idm"
    drives_itself = True
    """The actions it returns are ignored (a replay's trace records ``idm`` as every action)."""

    def __init__(self, agents: Sequence[str] | None = None) -> None:
        #: The agents whose vehicles it drives (``None``: every one); the others keep theirs (mixed autonomy).
        self.agents = None if agents is None else list(agents)

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        env.replace_controlled_vehicles(agents=self.agents)  # the scenario's rule-based driver

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        return dict.fromkeys(observations, env.scenario.idle_action())


class MixedPolicy:
    """Each agent slot driven by a policy of its own: another run's models, a baseline (cross-play, mixed
    autonomy; :mod:`ind_sb3.evaluation.partners`).

    Each distinct policy is reset once per episode, in the order of the first slot it drives, and acts for its own
    slots only. A baseline that replaces vehicles (IDM/MOBIL) must be built for its slots alone
    (``IDMPolicy(agents)``).

    :param slots: agent -> the policy that drives it (one object may drive several slots)
    :param name: leaderboard name
    """

    def __init__(self, slots: Mapping[str, Policy], name: str) -> None:
        self.slots = dict(slots)
        self.name = name
        self._policies: list[Policy] = []
        for policy in self.slots.values():
            if not any(policy is seen for seen in self._policies):
                self._policies.append(policy)

    def reset(self, env: HighwayMultiAgentEnv) -> None:
        for policy in self._policies:
            policy.reset(env)

    def act(self, env: HighwayMultiAgentEnv, observations: Mapping[str, np.ndarray]) -> dict[str, int]:
        actions: dict[str, int] = {}
        for policy in self._policies:
            own = {agent: obs for agent, obs in observations.items() if self.slots[agent] is policy}
            if own:
                actions.update(policy.act(env, own))
        return actions


#: name -> baseline policy, built from the evaluation seed (``python -m ind_sb3.evaluate --baseline NAME``).
BASELINES: dict[str, Callable[[int], Policy]] = {
    "random": RandomPolicy,
    "idle": lambda seed: ConstantPolicy("IDLE"),
    "slower": lambda seed: ConstantPolicy("SLOWER"),
    "idm": lambda seed: IDMPolicy(),
}


#: The baselines that drive a meta-action (:class:`ConstantPolicy`): none applies to an action type without
#: meta-actions (``ContinuousAction``, racetrack's ``DiscreteAction``).
META_ACTION_BASELINES = ("idle", "slower")


def applicable_baselines(env_id: str, env_config: Mapping[str, Any] | None = None) -> tuple[str, ...]:
    """The baselines the env id's scenario lists, without :data:`META_ACTION_BASELINES` when the env config's
    action type is not ``DiscreteMetaAction``."""
    baselines = scenario_class(env_id).baselines
    if env_config is None or env_config["action"]["type"] == "DiscreteMetaAction":
        return baselines
    return tuple(b for b in baselines if b not in META_ACTION_BASELINES)


def check_baseline(name: str, env_id: str, env_config: Mapping[str, Any] | None = None) -> None:
    """Refuse an unknown baseline, one the env id's scenario does not list (say, ``idle`` on racetrack-v0), or a
    meta-action baseline on an action type without meta-actions (``idle`` with highway's ``ContinuousAction``).

    :param env_config: the full env config whose action type applies (None: the scenario's list only)
    :raises ConfigError: naming the baselines accepted there
    """
    if name not in BASELINES:
        raise ConfigError(f"unknown baseline {name!r}{closest(name, BASELINES)}; accepted: " + ", ".join(BASELINES))
    scenario = scenario_class(env_id)
    if name not in scenario.baselines:
        raise ConfigError(
            f"baseline {name!r} does not apply to {env_id} (the {scenario.name} scenario); accepted there: "
            + ", ".join(scenario.baselines)
        )
    accepted = applicable_baselines(env_id, env_config)
    if name not in accepted:
        assert env_config is not None
        raise ConfigError(
            f"baseline {name!r} drives a meta-action, and {env_id}'s action.type {env_config['action']['type']!r} "
            "has none; accepted there: " + ", ".join(accepted)
        )
