"""What a scenario is: one highway-env traffic situation with correct per-agent signals for N learning vehicles.

A :class:`Scenario` subclass says, for its highway-env ids:

* its **default config** for N controlled vehicles (:attr:`Scenario.default_config`, merged over highway-env's
  own ``default_config()``; ``observation`` / ``action`` are *per-agent* configs) and which per-agent action types
  it supports (:attr:`Scenario.action_types`);
* how N controlled vehicles **spawn** (:meth:`Scenario.prepare` may bind N-agent vehicle creation on the instance,
  where highway-env creates a single ego vehicle: a scenario with :attr:`Scenario.spawn_slots` gets
  :meth:`Scenario.make_vehicles`, the controlled vehicles on their slots and then its :meth:`Scenario.make_traffic`);
* each agent's **reward**, **termination** and **success** (:meth:`agent_reward`, :meth:`agent_terminated`,
  :meth:`agent_succeeded`), evaluated for that agent's own vehicle;
* what the scenario's own ``step`` does besides the simulation (:meth:`after_step`: e.g. the intersection's
  traffic spawning), because :class:`ind_sb3.envs.multi_agent.HighwayMultiAgentEnv` steps the simulation itself
  rather than calling highway-env's ``step`` (whose reward, termination and observation follow vehicle 0 only);
* which **baselines** drive in it (:attr:`baselines`) and how highway-env's IDM/MOBIL driver takes over a
  controlled vehicle (:meth:`rule_based_vehicle`).

A scenario instance lives inside one env (``scenario.core`` is the unwrapped highway-env env). Adding a
scenario is one module in :mod:`ind_sb3.envs.scenarios` that subclasses :class:`Scenario`, plus its entry in
:data:`ind_sb3.envs.scenarios.SCENARIOS` and an experiment YAML.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any, ClassVar

import numpy as np

from ind_sb3.config import ConfigError


@dataclasses.dataclass(frozen=True)
class SpawnSlot:
    """Where one controlled vehicle starts: a lane, a distance along it, a speed and optionally a route."""

    lane_index: tuple[str, str, int]
    """highway-env lane index ``(from node, to node, lane id)``."""
    longitudinal: float
    """Distance along the lane [m]."""
    speed: float
    """Initial speed [m/s] (a meta-action vehicle also takes its target speed from it)."""
    destination: str | None = None
    """Node to plan a route to (``plan_route_to``), or None for no route."""
    lane_heading: bool = False
    """Start with the lane's heading; False keeps the vehicle class's default heading (0), as highway-env's own
    spawns on horizontal lanes do, so that the one-agent scene is the stock one bit for bit."""


class Scenario:
    """Per-agent signals of one highway-env scenario; subclasses override what differs from highway's."""

    #: Registry name, e.g. ``"highway"``; names the experiment YAML and leaderboard of the scenario.
    name: ClassVar[str] = ""
    #: The highway-env ids this scenario drives (the first is its default).
    env_ids: ClassVar[tuple[str, ...]] = ()
    #: ind_sb3's config deltas over highway-env's ``default_config()`` of the id (per-agent observation/action).
    default_config: ClassVar[Mapping[str, Any]] = {}
    #: Per-agent action types the scenario supports (the first is the default).
    action_types: ClassVar[tuple[str, ...]] = ("DiscreteMetaAction",)
    #: Why other action types are not supported, for the error message (empty: nothing to add).
    action_note: ClassVar[str] = ""
    #: The baselines (names of :data:`ind_sb3.evaluation.policies.BASELINES`) that make sense here.
    baselines: ClassVar[tuple[str, ...]] = ("random", "idle", "slower", "idm")
    #: What "success" means in the scenario's episode records and boards (``success_rate``), for the README.
    success: ClassVar[str] = "still driving, uncrashed, at the time limit"
    #: Where N controlled vehicles start, in agent order, when highway-env's class spawns a single ego (slot 0 is
    #: its ego); empty keeps highway-env's own spawning.
    spawn_slots: ClassVar[tuple[SpawnSlot, ...]] = ()
    #: No traffic vehicle starts closer than this to a controlled vehicle's centre (two car lengths) [m].
    spawn_clearance: ClassVar[float] = 10.0

    def __init__(self, core: Any) -> None:
        self.core = core

    # ---- configuration ---------------------------------------------------------------------------------------

    @classmethod
    def validate(cls, config: dict[str, Any]) -> None:
        """Check the merged config's scenario-specific values; raise :class:`ind_sb3.config.ConfigError`.

        By default: no more agents than :attr:`spawn_slots`, when the scenario has them.
        """
        n = config["controlled_vehicles"]
        if cls.spawn_slots and n > len(cls.spawn_slots):
            raise ConfigError(
                f"controlled_vehicles must be 1 to {len(cls.spawn_slots)} on {cls.env_ids[0]} (its spawn slots), "
                f"got {n!r}"
            )

    # ---- construction and stepping ---------------------------------------------------------------------------

    def prepare(self) -> None:
        """Called once after ``gymnasium.make``, before the first reset (bind N-agent spawning here).

        With :attr:`spawn_slots`, binds :meth:`make_vehicles` as the env instance's ``_make_vehicles`` (the env
        class's ``_reset`` calls ``self._make_vehicles()``); highway-env's classes stay stock.
        """
        if self.spawn_slots:
            self.core._make_vehicles = self.make_vehicles

    def make_vehicles(self) -> None:
        """N-agent ``_make_vehicles`` (bound by :meth:`prepare` when the scenario has :attr:`spawn_slots`).

        One controlled vehicle per slot, for the first ``controlled_vehicles`` slots, in agent order and first on the
        road (where highway-env puts its ego), with the action type's vehicle class; they become
        ``core.controlled_vehicles``, which highway-env's ``vehicle`` setter would reduce to one. Creating them
        draws no random numbers, so :meth:`make_traffic` draws exactly what the stock one-ego scene draws.
        """
        core = self.core
        road = core.road
        vehicles = []
        for slot in self.spawn_slots[: core.config["controlled_vehicles"]]:
            lane = road.network.get_lane(slot.lane_index)
            position = lane.position(slot.longitudinal, 0.0)
            if slot.lane_heading:
                vehicle = core.action_type.vehicle_class(
                    road, position, speed=slot.speed, heading=lane.heading_at(slot.longitudinal)
                )
            else:
                vehicle = core.action_type.vehicle_class(road, position, speed=slot.speed)
            if slot.destination is not None:
                vehicle.plan_route_to(slot.destination)
            road.vehicles.append(vehicle)
            vehicles.append(vehicle)
        core.controlled_vehicles = vehicles
        self.make_traffic()

    def make_traffic(self) -> None:
        """The stock ``_make_vehicles`` after its ego: the same draws, each vehicle through :meth:`add_traffic`."""
        raise NotImplementedError(f"{type(self).__name__} has spawn_slots but no make_traffic")

    def add_traffic(self, vehicle: Any) -> None:
        """Put a traffic vehicle on the road unless it would start within :attr:`spawn_clearance` of a controlled one.

        A vehicle left out has still been created (and its random numbers drawn), so the rest of the scene is the
        one highway-env would draw.
        """
        core = self.core
        if all(np.linalg.norm(vehicle.position - v.position) >= self.spawn_clearance for v in core.controlled_vehicles):
            core.road.vehicles.append(vehicle)

    def after_step(self) -> None:
        """What the scenario's own ``step`` does after the simulation, observation and reward (default: nothing)."""

    def idle_action(self) -> Any:
        """The action given to agents that are done (their vehicles stay in the simulation): the IDLE meta-action,
        or on ``ContinuousAction`` zero throttle and steering."""
        action_type = self.core.action_type.agents_action_types[0]
        if not hasattr(action_type, "actions_indexes"):
            return np.zeros(action_type.space().shape, dtype=np.float32)
        return action_type.actions_indexes["IDLE"]

    # ---- per-agent signals -----------------------------------------------------------------------------------

    @contextmanager
    def as_ego(self, index: int) -> Iterator[None]:
        """Put controlled vehicle ``index`` in highway-env's ego slot (``env.vehicle``) for the duration."""
        vehicles = self.core.controlled_vehicles
        if index == 0:
            yield
            return
        vehicles[0], vehicles[index] = vehicles[index], vehicles[0]
        try:
            yield
        finally:
            vehicles[0], vehicles[index] = vehicles[index], vehicles[0]

    def agent_reward(self, index: int, action: Any) -> float:
        """Agent ``index``'s reward for its own ``action``: highway-env's formula with its vehicle as the ego."""
        with self.as_ego(index):
            return float(self.core._reward(action))

    def agent_terminated(self, index: int) -> bool:
        """Whether agent ``index`` is done (crashed, arrived, off-road with ``offroad_terminal``)."""
        with self.as_ego(index):
            return bool(self.core._is_terminated())

    def truncated(self) -> bool:
        """Whether the time limit is reached (for every agent still driving)."""
        return bool(self.core._is_truncated())

    def agent_succeeded(self, index: int, terminated: bool, truncated: bool) -> bool:
        """Whether agent ``index``'s episode, which just ended, counts as a success (see :attr:`success`)."""
        return truncated and not bool(self.core.controlled_vehicles[index].crashed)

    def agent_info(self, index: int) -> dict[str, Any]:
        """Scenario-specific info keys of agent ``index`` (added to the env's common ones)."""
        return {}

    # ---- baselines -------------------------------------------------------------------------------------------

    def top_speed(self) -> float:
        """The discrete meta-actions' top speed (on highway, the reward's full speed); with actions that have no
        target speeds (``ContinuousAction``), the top of the reward's ``reward_speed_range``."""
        action_type = self.core.action_type.agents_action_types[0]
        if not hasattr(action_type, "target_speeds"):
            return float(max(self.core.config["reward_speed_range"]))
        return float(np.max(action_type.target_speeds))

    def rule_based_vehicle(self, vehicle: Any) -> Any:
        """highway-env's IDM/MOBIL driver in ``vehicle``'s state, at the meta-actions' top speed (a
        ``ContinuousAction`` vehicle, which has no target lane, gets its current lane as the target)."""
        from highway_env.vehicle.behavior import IDMVehicle

        if not hasattr(vehicle, "target_lane_index"):
            return lane_following_idm(vehicle, self.top_speed())
        idm = IDMVehicle.create_from(vehicle)
        idm.target_speed = self.top_speed()
        return idm


def lane_following_idm(vehicle: Any, target_speed: float) -> Any:
    """highway-env's IDM/MOBIL driver in ``vehicle``'s state (position, heading, speed), heading for its current lane
    at ``target_speed``."""
    from highway_env.vehicle.behavior import IDMVehicle

    return IDMVehicle(
        vehicle.road,
        vehicle.position,
        heading=vehicle.heading,
        speed=vehicle.speed,
        target_lane_index=vehicle.lane_index,
        target_speed=target_speed,
    )
