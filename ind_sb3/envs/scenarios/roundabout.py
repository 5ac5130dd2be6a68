"""roundabout-v0: a two-lane roundabout with four entries; N learning vehicles enter it and cross to the far exit.

highway-env's ``RoundaboutEnv`` spawns one ego vehicle (its ``_make_vehicles`` sets ``env.vehicle``, which
replaces ``controlled_vehicles``; HighwayEnv issue #551) and computes reward and termination for it alone. Here
:meth:`RoundaboutScenario.prepare` binds an N-agent ``_make_vehicles`` on the env instance:

* **Spawn layout** (:data:`SPAWN_SLOTS`, taken in order): agent 0 is the stock ego, 2.5 m before the end of the
  south access road at 8 m/s, with a route straight across to the north exit. The next agents take the same
  place on the west, east and north access roads, each routed to the opposite exit (so every agent crosses half
  the ring and meets the others' entries), then a second row 20 m behind on the four access roads. The traffic
  is highway-env's own (three cars on the ring near the south entry, one on the east access road at 50 m),
  drawn with the same random numbers; the access-road slots are at least 55 m from the traffic's spawn points,
  whose scatter is 2 m (normal), and a traffic car that would start within ``spawn_clearance`` (10 m) of
  a controlled vehicle is left out (its random numbers are still drawn). With one agent the scene is exactly the
  stock one.
* **Reward**: ``RoundaboutEnv._reward`` with the agent's vehicle in the ego slot and its own action: the speed
  index of its meta-action target speed (0, 8, 16 m/s), collision and lane change terms, normalised to [0, 1]
  over ``[collision, high_speed]``, times on-road.
* **Termination**: a crash (``RoundaboutEnv._is_terminated``); **truncation**: the time limit
  (``duration``, 11 s as in highway-env), for every agent still driving.
* **Success**: uncrashed at the time limit *and* out of the ring on its own exit road. highway-env neither ends
  the episode at an exit nor rewards reaching it, so an agent that waits at its entry would also survive to the
  time limit: leaving by the planned exit is what shows it negotiated the roundabout. The route is fixed at
  spawn (meta-actions only change lanes on the ring), so the exit reached is the planned one or none.
* **Baseline** ``idm``: highway-env's IDM/MOBIL driver keeps the agent's route, at the top meta-action speed;
  its reward's speed term is read on the meta-action speed grid (:class:`MetaSpeedIDMVehicle`), as an agent's.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import MDPVehicle

from ind_sb3.envs.scenarios.base import Scenario, SpawnSlot

_ENTRY_SPEED = 8.0  # the stock ego's speed: the middle meta-action speed, approaching the ring
_FRONT, _BACK = 125.0, 105.0  # along the 127.5 m access roads: the stock ego's place, and a row 20 m behind

#: (access road, exit node across the ring) per entry: south (the stock ego's), west, east, north.
_ENTRIES: tuple[tuple[tuple[str, str, int], str], ...] = (
    (("ser", "ses", 0), "nxs"),
    (("wer", "wes", 0), "exs"),
    (("eer", "ees", 0), "wxs"),
    (("ner", "nes", 0), "sxs"),
)

#: Where the controlled vehicles start, in agent order (agent 0 is the stock ego).
SPAWN_SLOTS: tuple[SpawnSlot, ...] = tuple(
    SpawnSlot(lane, longitudinal, _ENTRY_SPEED, destination=exit_node, lane_heading=True)
    for longitudinal in (_FRONT, _BACK)
    for lane, exit_node in _ENTRIES
)

DEFAULT_CONFIG: dict[str, Any] = {
    # Three agents, from the south, west and east entries: the west agent passes the south entry and the south
    # agent the east entry, so each one's crossing is another's merge.
    "controlled_vehicles": 3,
    # highway-env's own per-agent observation (Kinematics with absolute, normalised positions in a 200 m box),
    # meta-actions (target speeds 0, 8, 16 m/s), 11 s duration and rewards are kept: the library's task.
}


class MetaSpeedIDMVehicle(IDMVehicle):
    """highway-env's IDM/MOBIL driver whose speed index is its speed on the meta-actions' speed grid.

    The roundabout reward's speed term is ``MDPVehicle.get_speed_index(vehicle)``: an agent's index among the
    target speeds (0, 8, 16 m/s), but for any other vehicle the index of its speed among ``MDPVehicle``'s default
    speeds (20, 25, 30 m/s), so a stock IDM driving at 16 m/s would score as if standing still.
    """

    #: The meta-actions' target speeds [m/s], set by :meth:`RoundaboutScenario.rule_based_vehicle`.
    target_speeds: np.ndarray = MDPVehicle.DEFAULT_TARGET_SPEEDS

    @property
    def speed_index(self) -> int:
        """The grid index closest to the current speed (``MDPVehicle.speed_to_index`` on the same grid)."""
        return int(MDPVehicle.speed_to_index(self, self.speed))


class RoundaboutScenario(Scenario):
    name = "roundabout"
    env_ids = ("roundabout-v0",)
    default_config: ClassVar[dict[str, Any]] = DEFAULT_CONFIG
    success = "left the ring by its exit, uncrashed, by the time limit"
    spawn_slots = SPAWN_SLOTS

    def make_traffic(self) -> None:
        """The stock traffic, draw for draw (``RoundaboutEnv._make_vehicles`` after its ego).

        ``plan_route_to`` and ``randomize_behavior`` (which draws from ``road.np_random``, the env's generator) run
        before :meth:`add_traffic` decides, as in the stock order.
        """
        core = self.core
        road = core.road
        rng = core.np_random
        position_deviation = 2.0
        speed_deviation = 2.0
        destinations = ["exr", "sxr", "nxr"]
        other_vehicles_type = utils.class_from_path(core.config["other_vehicles_type"])
        incoming = other_vehicles_type.make_on_lane(
            road,
            ("we", "sx", 1),
            longitudinal=5.0 + rng.normal() * position_deviation,
            speed=16 + rng.normal() * speed_deviation,
        )
        if core.config["incoming_vehicle_destination"] is not None:
            destination = destinations[core.config["incoming_vehicle_destination"]]
        else:
            destination = rng.choice(destinations)
        self._add_routed(incoming, destination)
        for i in list(range(1, 2)) + list(range(-1, 0)):
            ring = other_vehicles_type.make_on_lane(
                road,
                ("we", "sx", 0),
                longitudinal=20.0 * float(i) + rng.normal() * position_deviation,
                speed=16.0 + rng.normal() * speed_deviation,
            )
            self._add_routed(ring, rng.choice(destinations))
        entering = other_vehicles_type.make_on_lane(
            road,
            ("eer", "ees", 0),
            longitudinal=50.0 + rng.normal() * position_deviation,
            speed=16.0 + rng.normal() * speed_deviation,
        )
        self._add_routed(entering, rng.choice(destinations))

    def _add_routed(self, vehicle: Any, destination: str) -> None:
        vehicle.plan_route_to(destination)
        vehicle.randomize_behavior()
        self.add_traffic(vehicle)

    def exited(self, index: int) -> bool:
        """Whether agent ``index``'s vehicle is on its exit's roads (past the ring, towards its destination)."""
        destination = SPAWN_SLOTS[index].destination
        from_node, to_node = self.core.controlled_vehicles[index].lane_index[:2]
        return destination in (from_node, to_node)

    def agent_succeeded(self, index: int, terminated: bool, truncated: bool) -> bool:
        return truncated and not bool(self.core.controlled_vehicles[index].crashed) and self.exited(index)

    def agent_info(self, index: int) -> dict[str, Any]:
        return {"exited": self.exited(index)}

    def rule_based_vehicle(self, vehicle: Any) -> Any:
        """IDM/MOBIL with the vehicle's route at the top meta-action speed (see :class:`MetaSpeedIDMVehicle`)."""
        target_speeds = self.core.action_type.agents_action_types[0].target_speeds
        idm = MetaSpeedIDMVehicle.create_from(vehicle)
        idm.target_speeds = np.asarray(target_speeds, dtype=float)
        idm.target_speed = float(np.max(target_speeds))
        return idm
