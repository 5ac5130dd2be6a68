"""highway-env with several controlled vehicles as a PettingZoo ``ParallelEnv`` with per-agent rewards.

highway-env's scenarios compute reward, termination and info for controlled vehicle 0 only (or, on the
intersection, their mean over the controlled vehicles). This env steps the same simulation but asks the id's
:class:`~ind_sb3.envs.scenarios.base.Scenario` for each agent's own reward, termination and success, computed with
highway-env's formulas for that agent's vehicle; the scenario also spawns N controlled vehicles where
highway-env spawns one, and does what the scenario's own ``step`` does besides the simulation.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, cast

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ind_sb3.envs import fast_sim
from ind_sb3.envs.observation import KinematicsObserver
from ind_sb3.envs.road import lane_neighbours
from ind_sb3.envs.rules import IND_SB3_ENV_KEYS, RulesConfig, RulesWrapper
from ind_sb3.envs.scenarios import scenario_class, validate_env_config
from ind_sb3.envs.scenarios.base import Scenario

AgentID = str


def agent_name(index: int) -> AgentID:
    """Name of the agent driving controlled vehicle ``index``."""
    return f"agent_{index}"


def highway_config(env_config: Mapping[str, Any]) -> dict[str, Any]:
    """Turn ind_sb3's env config (per-agent observation/action) into highway-env's multi-agent config."""
    config = {k: v for k, v in env_config.items() if k not in IND_SB3_ENV_KEYS}
    config["observation"] = {"type": "MultiAgentObservation", "observation_config": dict(env_config["observation"])}
    config["action"] = {"type": "MultiAgentAction", "action_config": dict(env_config["action"])}
    return config


class HighwayMultiAgentEnv(ParallelEnv):
    """Several learning vehicles on one highway-env road, each with its own reward and termination.

    An agent is done when its scenario says so (a crash; on some scenarios an arrival; leaving the road with
    ``offroad_terminal``); every agent still driving is truncated at the time limit; the shared episode ends when
    every agent is done. A finished agent leaves :attr:`agents`, while its vehicle stays in the simulation
    (highway-env brakes a crashed vehicle to a stop, an obstacle for the others). The info of an agent's last
    step says whether its episode was a ``success`` (the scenario's
    :attr:`~ind_sb3.envs.scenarios.base.Scenario.success`).

    :param env_id: a highway-env id of a registered scenario (:data:`ind_sb3.envs.scenarios.SCENARIOS`)
    :param config: full env config, as returned by :func:`ind_sb3.envs.scenarios.validate_env_config`
    :param render_mode: None or ``"rgb_array"``
    :param fast_observation: compute the Kinematics observation with ind_sb3's vectorised observer (identical
        values, several times faster); False uses highway-env's own pandas implementation
    :param fast_simulation: install :mod:`ind_sb3.envs.fast_sim` on the highway-env instance (bit-identical
        trajectories, several times faster simulation step); False runs highway-env's own ``Road.act``/``step``
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "ind_sb3_highway_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        env_id: str,
        config: Mapping[str, Any],
        render_mode: str | None = None,
        fast_observation: bool = True,
        fast_simulation: bool = True,
    ) -> None:
        import highway_env  # noqa: F401  (registers the ids)

        self.env_id = env_id
        self.env_config = dict(config)
        self.render_mode = render_mode
        with warnings.catch_warnings():
            # gymnasium calls every v0 id with a v1 "out of date"; the scenarios drive the v0 ids on purpose (the
            # v1 ids are highway-env's connected-lane variants, another task).
            warnings.filterwarnings("ignore", message=r".*is out of date\. You should consider upgrading")
            stock = gymnasium.make(env_id, config=highway_config(config), render_mode=render_mode)
        self.core: Any = cast(Any, stock).unwrapped
        #: The per-agent signals of this env id's scenario.
        self.scenario: Scenario = scenario_class(env_id)(self.core)
        self.scenario.prepare()
        if fast_simulation:
            fast_sim.install(self.core)
        n_agents = int(config["controlled_vehicles"])
        self.possible_agents: list[AgentID] = [agent_name(i) for i in range(n_agents)]
        self.agents: list[AgentID] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        obs_space = self.core.observation_space[0]
        act_space = self.core.action_space[0]
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self._idle_action = self.scenario.idle_action()
        self._discrete_actions = isinstance(act_space, spaces.Discrete)
        self._observer = None
        if fast_observation:
            self._observer = KinematicsObserver(self.core, dict(config["observation"]))
        self._distance = np.zeros(n_agents)
        self._steps = 0
        self._crashes: list[tuple[str, str]] = [NO_CRASH] * n_agents
        #: Per agent: whether :meth:`replace_controlled_vehicles` gave it a driver of its own since the last reset.
        self._drives_itself = [False] * n_agents

    # PettingZoo requires these to return the same object every call.
    def observation_space(self, agent: AgentID) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: AgentID) -> spaces.Space:
        return self.action_spaces[agent]

    def _observe(self) -> tuple[np.ndarray, ...]:
        if self._observer is None:
            return tuple(self.core.observation_type.observe())
        return tuple(self._observer.observe(self.core.controlled_vehicles))

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[AgentID, np.ndarray], dict[AgentID, dict]]:
        if self._observer is not None:
            self._observer.reset()
        stock_obs = self._reset_core(seed, options)
        observations = stock_obs if self._observer is None else self._observe()
        self.agents = list(self.possible_agents)
        self._distance[:] = 0.0
        self._steps = 0
        self._drives_itself = [False] * len(self.possible_agents)
        self._crashes = [NO_CRASH] * len(self.possible_agents)
        obs = {a: observations[i] for i, a in enumerate(self.agents)}
        infos = {a: self._agent_info(i) for i, a in enumerate(self.agents)}
        return obs, infos

    def _reset_core(self, seed: int | None, options: dict | None) -> Any:
        """``core.reset(seed, options)``'s observation; with the fast observer, the reset without the stock one.

        highway-env's reset ends with its own observation (pandas, most of a reset's cost), which the fast
        observer would replace; with ``order="shuffled"`` it would also draw from ``env.np_random`` once more
        than the stock env does. Its ``observe`` is disabled for that one call, on the observation type the
        reset creates; the stock ``_info`` that follows ignores the observation.
        """
        from highway_env.envs.common.abstract import AbstractEnv

        core = self.core
        if self._observer is None or type(core)._info is not AbstractEnv._info:
            return core.reset(seed=seed, options=options)[0]
        previous = core.__dict__.get("define_spaces")

        def define_spaces() -> None:
            if previous is None:
                type(core).define_spaces(core)
            else:
                previous()
            core.observation_type.observe = _no_observation

        core.define_spaces = define_spaces
        try:
            core.reset(seed=seed, options=options)
        finally:
            if previous is None:
                del core.define_spaces
            else:
                core.define_spaces = previous
            vars(core.observation_type).pop("observe", None)
        return None

    def configure_traffic(self, traffic: Mapping[str, Any]) -> None:
        """Drive with other traffic from the next reset on: set highway-env config keys that only place or spawn
        vehicles (a curriculum's phase, :mod:`ind_sb3.envs.curriculum`, checked there), in :attr:`env_config` and
        in the stock env's config, which highway-env reads when it places vehicles."""
        self.env_config.update(traffic)
        self.core.config.update(traffic)

    def step(self, actions: Mapping[AgentID, Any]) -> tuple[dict, dict, dict, dict, dict]:
        return self.step_joint(self.joint_action(actions))

    def joint_action(self, actions: Mapping[AgentID, Any]) -> tuple:
        """The actions as highway-env's multi-agent action type takes them: one per controlled vehicle, in agent
        order; IDLE for an agent that is done or gave none."""
        return tuple(
            self._action(actions[a]) if a in actions and a in self.agents else self._idle_action
            for a in self.possible_agents
        )

    def step_joint(
        self, joint: tuple, before_simulate: Callable[[tuple], None] | None = None
    ) -> tuple[dict, dict, dict, dict, dict]:
        """:meth:`step` with the actions as :meth:`joint_action` gives them; each agent's reward reads its own.

        :param before_simulate: the one hook of the step (a layer such as :class:`ind_sb3.envs.rules.RulesWrapper`
            uses it): called with the joint action after the action type applied it to the vehicles (their target
            speeds and lanes set) and before the first simulation frame, so it may change those targets. Without it
            the simulation applies the actions itself in its first frame, as highway-env's ``step`` does; the two
            are the same simulation when the hook changes nothing.
        """
        core = self.core
        before = np.array([v.position for v in core.controlled_vehicles], dtype=float)
        crashed_before = [bool(v.crashed) for v in core.controlled_vehicles]
        # AbstractEnv.step without its own observation/reward/info, which would be computed for vehicle 0 only
        # (and the stock observation alone is half the cost of a step).
        core.time += 1 / core.config["policy_frequency"]
        if before_simulate is not None:
            # What _simulate does with the actions in its first frame, then the hook, then the frames (road.act
            # recomputes every vehicle's control from its target speed in each of them).
            core.action_type.act(joint)
            before_simulate(joint)
        core._simulate(None if before_simulate is not None else joint)
        self._steps += 1
        after = np.array([v.position for v in core.controlled_vehicles], dtype=float)
        self._distance += np.linalg.norm(after - before, axis=1)
        for i, vehicle in enumerate(core.controlled_vehicles):
            if vehicle.crashed and not crashed_before[i]:
                self._crashes[i] = crash_partner(core, vehicle)

        observations = self._observe()
        scenario = self.scenario
        truncated_now = scenario.truncated()
        obs, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in self.agents:
            i = self._index[agent]
            reward = scenario.agent_reward(i, joint[i])
            terminated = scenario.agent_terminated(i)
            obs[agent] = observations[i]
            rewards[agent] = reward
            terminations[agent] = terminated
            truncations[agent] = truncated_now and not terminated
            infos[agent] = self._agent_info(i)
            if terminated or truncations[agent]:
                infos[agent]["success"] = scenario.agent_succeeded(i, terminated, truncations[agent])
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        scenario.after_step()
        return obs, rewards, terminations, truncations, infos

    def _action(self, action: Any) -> Any:
        """One agent's action as highway-env's action type takes it (an int for discrete action spaces)."""
        if self._discrete_actions:
            return int(action)
        return np.asarray(action, dtype=np.float32)

    def _agent_info(self, index: int) -> dict[str, Any]:
        vehicle = self.core.controlled_vehicles[index]
        lanes = self.core.road.network.all_side_lanes(vehicle.lane_index)
        crashed = bool(vehicle.crashed)
        return {
            "speed": float(vehicle.speed),
            "crashed": crashed,
            # A crash in the first step of an episode is a spawn collision: at density 5 vehicles start about one
            # car length apart, and no policy can avoid some of these.
            "spawn_crash": crashed and self._steps == 1,
            "crash_with": self._crashes[index][0],
            "crash_side": self._crashes[index][1],
            "distance": float(self._distance[index]),
            "lane": int(vehicle.lane_index[2]),
            "right_lane": int(vehicle.lane_index[2]) == len(lanes) - 1,
            "on_road": bool(vehicle.on_road),
            **self.scenario.agent_info(index),
        }

    def replace_controlled_vehicles(
        self, factory: Callable[[Any], Any] | None = None, agents: Sequence[AgentID] | None = None
    ) -> None:
        """Swap the controlled vehicles of ``agents`` (default: every one) for ``factory(vehicle)`` (same state,
        other driver), after a reset.

        ``factory`` defaults to the scenario's rule-based (IDM/MOBIL) driver. The new vehicles take the old ones'
        places on the road, in ``controlled_vehicles`` and in the observation and action types, so rewards and
        observations follow them. Until the next reset they choose their own actions (the ones passed for them are
        ignored; :meth:`drives_itself` says which do, so that a rules layer stands aside for them); the other
        agents' vehicles keep their drivers.
        """
        core = self.core
        factory = factory or self.scenario.rule_based_vehicle
        chosen = self.possible_agents if agents is None else list(agents)
        unknown = [a for a in chosen if a not in self._index]
        if unknown:
            raise ValueError(f"unknown agents {unknown}; this env has {self.possible_agents}")
        for agent in chosen:
            i = self._index[agent]
            old = core.controlled_vehicles[i]
            new = factory(old)
            core.road.vehicles[core.road.vehicles.index(old)] = new
            core.controlled_vehicles[i] = new
            self._drives_itself[i] = True
        core.define_spaces()
        if self._observer is not None:
            self._observer.reset()

    def drives_itself(self, agent: AgentID) -> bool:
        """Whether :meth:`replace_controlled_vehicles` gave the agent's vehicle a driver of its own (until the next
        reset): the actions passed for it are ignored."""
        return self._drives_itself[self._index[agent]]

    def render(self) -> np.ndarray | None:
        return self.core.render()

    def close(self) -> None:
        self.core.close()

    def state(self) -> np.ndarray:
        return np.stack(self._observe())


NO_CRASH: tuple[str, str] = ("", "")
"""``crash_with`` and ``crash_side`` of an agent that has not crashed."""


def crash_partner(core: Any, vehicle: Any) -> tuple[str, str]:
    """What ``vehicle`` crashed into in the step just simulated, and where it was: ``(crash_with, crash_side)``.

    highway-env marks both parties of a collision ``crashed`` without saying who hit whom, so the partner is the
    nearest other crashed vehicle or object at the end of the step (a wreck from an earlier crash counts).
    ``crash_with`` is ``"agent"`` (another controlled vehicle), ``"traffic"`` (a vehicle of the traffic) or
    ``"object"`` (an obstacle or other road object). ``crash_side`` is where the partner was in ``vehicle``'s frame:
    ``"ahead"`` (it drove into the partner's back), ``"behind"`` (the partner drove into it) or ``"beside"`` (a
    side collision, typically a lane change), whichever axis the offset is larger along, each measured in the
    vehicles' mean length (along the heading) or width (across it).
    """
    road = core.road
    others = [o for o in [*road.vehicles, *road.objects] if o is not vehicle and getattr(o, "crashed", False)]
    if not others:
        return ("unknown", "unknown")  # highway-env's collisions mark both parties: not seen
    offsets = [np.asarray(o.position, dtype=float) - np.asarray(vehicle.position, dtype=float) for o in others]
    nearest = int(np.argmin([np.hypot(*d) for d in offsets]))
    partner, offset = others[nearest], offsets[nearest]
    kind = road_object_kind(core, partner)
    heading = np.array([np.cos(vehicle.heading), np.sin(vehicle.heading)])
    along = float(offset @ heading)
    across = float(offset[0] * -heading[1] + offset[1] * heading[0])
    length = (vehicle.LENGTH + partner.LENGTH) / 2
    width = (vehicle.WIDTH + partner.WIDTH) / 2
    if abs(along) / length < abs(across) / width:
        return (kind, "beside")
    return (kind, "ahead" if along > 0 else "behind")


def time_to_collision(core: Any, vehicle: Any) -> float:
    """Seconds until ``vehicle`` meets what is ahead of or behind it in its lane at their current speeds (inf: never).

    The smaller of the front and rear :func:`lane_neighbours`' ``gap / closing`` over those whose gap shrinks.
    """
    times = [n[1] / n[2] for n in lane_neighbours(core, vehicle) if n is not None and n[2] > 0]
    return min(times, default=float("inf"))


def road_object_kind(core: Any, obj: Any) -> str:
    """``"agent"`` (a controlled vehicle), ``"traffic"`` (any other vehicle) or ``"object"`` (an obstacle...)."""
    from highway_env.vehicle.kinematics import Vehicle

    if any(obj is v for v in core.controlled_vehicles):
        return "agent"
    return "traffic" if isinstance(obj, Vehicle) else "object"


def _no_observation() -> None:
    """Stands in for the stock ``observe`` during a reset whose observation the fast observer computes."""
    return None


def make_env(
    env_id: str = "highway-v0",
    config: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
    fast_observation: bool = True,
    fast_simulation: bool = True,
) -> HighwayMultiAgentEnv:
    """Build the multi-agent env of a highway-env id, the paper's setup by default; behind the config's rules
    (:class:`ind_sb3.envs.rules.RulesWrapper`, which has the env's attributes) when any is on.

    :param env_id: an id of a registered scenario (:func:`ind_sb3.envs.scenarios.env_ids`): ``highway-v0`` (default),
        ``highway-fast-v0``, ...
    :param config: highway-env config merged over the scenario's defaults (highway: 3 agents, 10 vehicles,
        density 5, Kinematics with ``cos_h``, DiscreteMetaAction); nested ``observation`` / ``action`` dicts are
        merged per key and unknown keys are rejected with the closest valid ones
    :param render_mode: None or ``"rgb_array"``
    :param fast_observation: use ind_sb3's vectorised Kinematics observation (identical values)
    :param fast_simulation: use ind_sb3's faster simulation step (bit-identical trajectories)
    :raises ind_sb3.config.ConfigError: on an unknown env id or config key
    """
    full = validate_env_config(env_id, config or {})
    return build_env(env_id, full, render_mode, fast_observation, fast_simulation)


def build_env(
    env_id: str,
    config: Mapping[str, Any],
    render_mode: str | None = None,
    fast_observation: bool = True,
    fast_simulation: bool = True,
) -> HighwayMultiAgentEnv:
    """The env of a full env config (a run's ``config.yaml``), behind its rules when any is on."""
    env = HighwayMultiAgentEnv(
        env_id, config, render_mode=render_mode, fast_observation=fast_observation, fast_simulation=fast_simulation
    )
    rules = RulesConfig.from_env(config)
    return cast(HighwayMultiAgentEnv, RulesWrapper(env, rules)) if rules.any else env


def max_episode_steps(env_config: Mapping[str, Any]) -> int:
    """Decision steps in a full-length episode (highway-env truncates once ``time >= duration``)."""
    return int(np.ceil(env_config["duration"] * env_config["policy_frequency"] - 1e-9))
