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

from ind_sb3.envs.scenarios import IND_SB3_ENV_KEYS, scenario_class, validate_env_config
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
            from ind_sb3.envs import fast_sim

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
            from ind_sb3.envs.observation import KinematicsObserver

            self._observer = KinematicsObserver(self.core, dict(config["observation"]))
        self._distance = np.zeros(n_agents)
        self._steps = 0
        self._crashes: list[tuple[str, str]] = [NO_CRASH] * n_agents
        names = dict(getattr(self.core.action_type.agents_action_types[0], "actions", {}))
        #: The side (``"left"`` / ``"right"``) of each lane-change action index (DiscreteMetaAction).
        self._lane_sides = {i: n.removeprefix("LANE_").lower() for i, n in names.items() if n.startswith("LANE_")}
        self._shield = bool(config.get("lane_change_shield", False))
        #: ``lane_change_shield_merges``: the rule also reads the lane beyond the new one (cars that may merge in).
        self._merges = bool(config.get("lane_change_shield_merges", False))
        self._shielded = [False] * n_agents
        #: ``headway_shield``'s time to collision [s] (0: off), the SLOWER action it drives instead, and whether
        #: it did for each agent's last action.
        self._headway = float(config.get("headway_shield", 0.0))
        #: ``headway_shield_anticipate``: the rule reads the closing speed at the speed the action heads for.
        self._anticipate = bool(config.get("headway_shield_anticipate", False))
        #: ``headway_shield_stop``: a SLOWER that leaves the car ahead too near may brake below the lowest target
        #: speed, to that car's speed (:meth:`_brake_to_the_car_ahead`); whether it did for each agent's last action.
        self._stop = bool(config.get("headway_shield_stop", False))
        self._stopped = [False] * n_agents
        indices = {n: i for i, n in names.items()}
        self._slower_action, self._faster_action = indices.get("SLOWER"), indices.get("FASTER")
        self._braked = [False] * n_agents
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
        self._shielded = [False] * len(self.possible_agents)
        self._braked = [False] * len(self.possible_agents)
        self._stopped = [False] * len(self.possible_agents)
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

    def step(self, actions: Mapping[AgentID, Any]) -> tuple[dict, dict, dict, dict, dict]:
        core = self.core
        joint = tuple(
            self._action(actions[a]) if a in actions and a in self.agents else self._idle_action
            for a in self.possible_agents
        )
        # The shields act on the policy's decisions; vehicles that drive themselves (IDM/MOBIL) make none.
        stop = self._stop and not all(self._drives_itself)
        if self._shield:
            joint = self._shield_lane_changes(joint)
        if self._headway:
            joint = self._shield_headway(joint)
        before = np.array([v.position for v in core.controlled_vehicles], dtype=float)
        crashed_before = [bool(v.crashed) for v in core.controlled_vehicles]
        # AbstractEnv.step without its own observation/reward/info, which would be computed for vehicle 0 only
        # (and the stock observation alone is half the cost of a step).
        core.time += 1 / core.config["policy_frequency"]
        if stop:
            # What _simulate does with the actions in its first frame, then the lower target speeds, then the
            # frames (road.act recomputes every vehicle's control from its target speed in each of them).
            core.action_type.act(joint)
            self._brake_to_the_car_ahead(joint)
        core._simulate(None if stop else joint)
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

    def _shield_lane_changes(self, joint: tuple) -> tuple:
        """``lane_change_shield``: each lane change into a gap :func:`lane_change_is_safe` refuses becomes IDLE.

        The model keeps the action it chose (its replay buffer or rollout stores that one); the road sees IDLE,
        and the agent's info says ``shielded``.
        """
        shielded = []
        for i, (action, vehicle) in enumerate(zip(joint, self.core.controlled_vehicles, strict=True)):
            side = None if self._drives_itself[i] else self._lane_sides.get(action)
            self._shielded[i] = side is not None and not lane_change_is_safe(self.core, vehicle, side, self._merges)
            shielded.append(self._idle_action if self._shielded[i] else action)
        return tuple(shielded)

    def _shield_headway(self, joint: tuple) -> tuple:
        """``headway_shield``: an action that keeps an agent too near the car ahead (:func:`headway_is_safe`)
        becomes SLOWER; the model keeps the action it chose, and the agent's info says ``braked``."""
        braked = []
        for i, (action, vehicle) in enumerate(zip(joint, self.core.controlled_vehicles, strict=True)):
            side = self._lane_sides.get(action)
            speed = speed_heading_for(vehicle, action == self._faster_action) if self._anticipate else None
            self._braked[i] = (
                not self._drives_itself[i]
                and action != self._slower_action
                and not headway_is_safe(self.core, vehicle, self._headway, side, speed)
            )
            braked.append(self._slower_action if self._braked[i] else action)
        return tuple(braked)

    def _brake_to_the_car_ahead(self, joint: tuple) -> None:
        """``headway_shield_stop``: after the actions are applied, each agent driven as SLOWER (its own choice or
        the headway shield's) whose car ahead is still too near under the rule (:func:`headway_is_safe` at the
        speeds now) and slower than SLOWER's target speed targets that car's speed instead (0 at the least).

        A meta-action vehicle cannot brake below the lowest of its ``target_speeds`` (20 m/s by default), so a
        standing wreck ahead was out of the shield's reach. The next decision's action sets the target again
        (IDLE keeps it, FASTER / SLOWER move from the speed reached); the agent's info says ``stopped``.
        """
        for i, (action, vehicle) in enumerate(zip(joint, self.core.controlled_vehicles, strict=True)):
            slower = action == self._slower_action and not self._drives_itself[i]
            ahead = car_ahead_speed(self.core, vehicle, self._headway) if slower else None
            self._stopped[i] = ahead is not None and not vehicle.crashed and bool(ahead < vehicle.target_speed)
            if ahead is not None and self._stopped[i]:
                vehicle.target_speed = max(0.0, ahead)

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
            **({"shielded": self._shielded[index]} if self._shield else {}),
            **({"braked": self._braked[index]} if self._headway else {}),
            **({"stopped": self._stopped[index]} if self._stop else {}),
            **self.scenario.agent_info(index),
        }

    def replace_controlled_vehicles(
        self, factory: Callable[[Any], Any] | None = None, agents: Sequence[AgentID] | None = None
    ) -> None:
        """Swap the controlled vehicles of ``agents`` (default: every one) for ``factory(vehicle)`` (same state,
        other driver), after a reset.

        ``factory`` defaults to the scenario's rule-based (IDM/MOBIL) driver. The new vehicles take the old ones'
        places on the road, in ``controlled_vehicles`` and in the observation and action types, so rewards and
        observations follow them. Until the next reset the shields stand aside for them: the new drivers choose
        their own actions (the ones passed for them are ignored), and their ``shielded`` / ``braked`` /
        ``stopped`` stay false; the other agents' vehicles keep their drivers and the rules.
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


def lane_neighbours(
    core: Any, vehicle: Any, lane_index: tuple | None = None
) -> tuple[tuple[Any, float, float] | None, tuple[Any, float, float] | None]:
    """The nearest vehicle or object ahead of ``vehicle`` in a lane and the nearest behind, as ``(it, gap, closing)``.

    The neighbours are highway-env's ``road.neighbour_vehicles`` in ``lane_index`` (default: the vehicle's own
    lane; another lane, such as :func:`side_lane_index`'s, measures what is beside it there). ``gap`` is bumper
    to bumper along that lane [m] (0 when they overlap); ``closing`` is how fast the gap shrinks [m/s] (the rear
    one's speed minus the front one's, along the lane at ``vehicle``; negative when it grows). None where there
    is none.
    """
    lane_index = lane_index or vehicle.lane_index
    if not lane_index:
        return None, None
    lane = core.road.network.get_lane(lane_index)
    s_vehicle = lane.local_coordinates(vehicle.position)[0]
    heading = lane.heading_at(s_vehicle)
    direction = np.array([np.cos(heading), np.sin(heading)])
    own_speed = float(np.asarray(vehicle.velocity) @ direction)
    found: list[tuple[Any, float, float] | None] = []
    for other, sign in zip(core.road.neighbour_vehicles(vehicle, lane_index), (1.0, -1.0), strict=True):
        if other is None:
            found.append(None)
            continue
        gap = abs(lane.local_coordinates(other.position)[0] - s_vehicle) - (vehicle.LENGTH + other.LENGTH) / 2
        closing = sign * (own_speed - float(np.asarray(other.velocity) @ direction))
        found.append((other, max(float(gap), 0.0), closing))
    return found[0], found[1]


def side_lane_index(core: Any, vehicle: Any, side: str, lane_index: tuple | None = None) -> tuple | None:
    """The lane beside ``lane_index`` (default: ``vehicle``'s lane): ``side`` ``"left"`` (lane id - 1, highway-env's
    lane 0 is the leftmost) or ``"right"`` (id + 1); None at the road's edge, where ``LANE_LEFT`` / ``LANE_RIGHT``
    keep the lane."""
    lane_index = lane_index or vehicle.lane_index
    if not lane_index:
        return None
    _from, _to, _id = lane_index
    side_id = _id - 1 if side == "left" else _id + 1
    lanes = core.road.network.all_side_lanes(lane_index)
    return (_from, _to, side_id) if 0 <= side_id < len(lanes) else None


#: :func:`lane_change_is_safe`'s rule: the nearest vehicles ahead and behind in the new lane must be at least this
#: far away, bumper to bumper [m] ...
SAFE_LANE_CHANGE_GAP = 5.0
#: ... and, where the gap to one shrinks, at least this many seconds from meeting it [s].
SAFE_LANE_CHANGE_TTC = 2.0


def gap_is_unsafe(gap: Any, closing: Any, ttc: float = SAFE_LANE_CHANGE_TTC) -> Any:
    """The shields' rule on one neighbour: within :data:`SAFE_LANE_CHANGE_GAP` m, or closing in to meet it within
    ``ttc`` s (the lane-change shield's :data:`SAFE_LANE_CHANGE_TTC`, or ``headway_shield``'s). Takes floats,
    arrays or pandas columns (NaN, nobody: safe)."""
    return (gap < SAFE_LANE_CHANGE_GAP) | ((closing > 0) & (gap < closing * ttc))


def lane_change_is_safe(core: Any, vehicle: Any, side: str, merges: bool = False) -> bool:
    """Whether ``vehicle`` may change to the lane on its ``side`` (``"left"`` / ``"right"``) under the shield's rule.

    Safe unless the nearest vehicle or object ahead of it or behind it in that lane (:func:`lane_neighbours`) is
    within :data:`SAFE_LANE_CHANGE_GAP` m, or closing in on it faster than that gap lasts
    :data:`SAFE_LANE_CHANGE_TTC` s. The lane is the one highway-env's ``LANE_LEFT`` / ``LANE_RIGHT`` would aim at
    (beside the lane the vehicle is heading for). At the road's edge there is none and nothing changes: safe.

    ``merges`` (``lane_change_shield_merges``): the nearest vehicles in the lane beyond that one are read by the same
    rule as if they were in it, since they may move into it in the same step (highway-env's MOBIL drivers do not
    yield to a car merging in behind them).
    """
    lane_index = side_lane_index(core, vehicle, side, getattr(vehicle, "target_lane_index", None))
    lanes = [lane_index]
    if merges and lane_index is not None:
        lanes.append(side_lane_index(core, vehicle, side, lane_index))
    return not any(
        n is not None and gap_is_unsafe(n[1], n[2])
        for lane in lanes
        if lane is not None
        for n in lane_neighbours(core, vehicle, lane)
    )


def headway_is_safe(core: Any, vehicle: Any, ttc: float, side: str | None = None, speed: float | None = None) -> bool:
    """Whether ``vehicle`` may keep its action under ``headway_shield``'s rule (else it is driven as SLOWER).

    Safe unless the nearest vehicle or object ahead of it (:func:`lane_neighbours`) is within
    :data:`SAFE_LANE_CHANGE_GAP` m, or closing in on it faster than that gap lasts ``ttc`` s, in the lanes it is
    driving in: the new lane of a lane change to ``side`` (``"left"`` / ``"right"``; the lane-change shield checks
    that lane's gaps), otherwise its lane and, in the middle of a lane change, the lane it is heading for.

    ``speed`` (``headway_shield_anticipate``; :func:`speed_heading_for`) is the speed the action heads for [m/s]:
    where it is above the vehicle's speed, the closing speed is read as if the vehicle drove at it (the closing
    speed now plus the difference), so that an acceleration towards the car ahead is braked before it is made.
    """
    speed_up = max(0.0, speed - float(vehicle.speed)) if speed is not None else 0.0
    return not fronts_too_near(core, vehicle, ttc, side, speed_up)


def fronts_too_near(core: Any, vehicle: Any, ttc: float, side: str | None = None, speed_up: float = 0.0) -> list[Any]:
    """The nearest vehicles or objects ahead that :func:`headway_is_safe`'s rule finds too near, one per lane it
    reads (the new lane of a lane change to ``side``, otherwise its lane and the lane it is heading for), the
    closing speeds read ``speed_up`` m/s higher."""
    heading_for = getattr(vehicle, "target_lane_index", None) or vehicle.lane_index
    new_lane = side_lane_index(core, vehicle, side, heading_for) if side else None
    lanes = [new_lane] if new_lane else list(dict.fromkeys([vehicle.lane_index, heading_for]))
    fronts = [lane_neighbours(core, vehicle, lane_index)[0] for lane_index in lanes]
    return [f[0] for f in fronts if f is not None and gap_is_unsafe(f[1], f[2] + speed_up, ttc)]


def car_ahead_speed(core: Any, vehicle: Any, ttc: float) -> float | None:
    """The speed [m/s] of the slowest car ahead of ``vehicle`` that :func:`headway_is_safe`'s rule finds too near
    (in its lane and, in the middle of a lane change, the lane it is heading for), or None where none is."""
    speeds = [float(getattr(front, "speed", 0.0)) for front in fronts_too_near(core, vehicle, ttc)]  # objects: 0
    return min(speeds, default=None)


def speed_heading_for(vehicle: Any, faster: bool) -> float:
    """The target speed [m/s] a DiscreteMetaAction leaves ``vehicle`` (a highway-env ``MDPVehicle``) with, SLOWER
    aside: FASTER (``faster``) raises it to the next of its ``target_speeds`` above its speed, as
    ``MDPVehicle.act`` does; IDLE and the lane changes keep its ``target_speed``."""
    if not faster:
        return float(vehicle.target_speed)
    index = min(int(vehicle.speed_to_index(vehicle.speed)) + 1, len(vehicle.target_speeds) - 1)
    return float(vehicle.index_to_speed(index))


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
    """Build the multi-agent env of a highway-env id, the paper's setup by default.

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
    return HighwayMultiAgentEnv(
        env_id, full, render_mode=render_mode, fast_observation=fast_observation, fast_simulation=fast_simulation
    )


def max_episode_steps(env_config: Mapping[str, Any]) -> int:
    """Decision steps in a full-length episode (highway-env truncates once ``time >= duration``)."""
    return int(np.ceil(env_config["duration"] * env_config["policy_frequency"] - 1e-9))
