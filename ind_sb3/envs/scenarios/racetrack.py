"""racetrack-v0: a two-lane closed circuit with tight curves, where every agent steers to stay in its lane.

highway-env's ``RacetrackEnv`` spawns N controlled vehicles but computes reward and termination for vehicle 0,
and its action term is the norm of the *joint* action. Here each agent gets highway-env's formula for its own
vehicle and its own action:

* **actions**: ``DiscreteAction`` by default, highway-env's quantised ``ContinuousAction`` (steering only, like
  the stock racetrack; the speed stays at the lane's 10 m/s), which DQN, QR-DQN and every other discrete learner
  take; the number of values per axis is odd, so that straight ahead (and, with ``longitudinal``, constant speed)
  is one of them. Or highway-env's own default, ``ContinuousAction``, for SAC, TD3, DDPG and the actor-critic
  on-policy learners: given without options it keeps the stock racetrack's (``longitudinal: false``, steering
  over +-45 degrees); ``longitudinal: true`` adds the throttle;
* **reward**: ``RacetrackEnv._reward`` with the agent's vehicle as the ego (lane centering, collision,
  on-road factor, the lmap to [0, 1]) and ``action_reward`` times the norm of the agent's own *continuous*
  action (the value its discrete index stands for, or the continuous action it gave, as the stock env takes it,
  unclipped; a rule-based driver's is its applied steering on the same [-1, 1] scale), where the stock env would
  take the norm of the joint action, or of a discrete index;
* **termination**: a crash, or leaving the road (``terminate_off_road``, on by default). An agent that left the
  road is out of the race: its vehicle is taken off the track after that step (it would otherwise drive on
  straight across the infield at full speed). A crashed vehicle stays, braking to a stop;
* **success**: still on the track, uncrashed, at the time limit;
* **spawning**: highway-env's, vehicle 0 on the first straight; the others, which highway-env places 20-50 m
  into a random lane whatever its length (often past the end of a short one, off the road) and with no
  distance to the other vehicles, are drawn again, uniformly on a random lane, until they are on the road and
  20 m (highway-env's own distance against early collisions) from every vehicle already placed;
* **baselines**: random (uniform over the discrete actions, or in the continuous action box) and idm
  (highway-env's IDM/MOBIL driver following the lanes at the agents' speed). The idle and slower meta-actions do
  not exist for ``DiscreteAction`` or ``ContinuousAction``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.config import ConfigError
from ind_sb3.envs.scenarios.base import Scenario, lane_following_idm

#: Distance from every placed vehicle an agent spawns at [m], highway-env's own for the racetrack's traffic.
SPAWN_CLEARANCE = 20.0
#: Draws of a spawn place before the track counts as too crowded for the requested vehicles.
SPAWN_ATTEMPTS = 1000

DEFAULT_CONFIG: dict[str, Any] = {
    # Three learners on one circuit: each is the others' traffic, besides highway-env's one IDM car.
    "controlled_vehicles": 3,
    # One lap of the inner lane (348 m at 10 m/s) takes about 35 s, so 40 s passes every curve once; the stock
    # 300 s (1500 decisions, eight laps of the same curves) makes an episode 7.5 times as long to simulate.
    "duration": 40,
    # Kinematics for ind_sb3's CNN (the stock OccupancyGrid is not supported): the stock default rows, plus
    # the heading and the ego's lateral and angular offsets from its lane, which the lane-centering reward
    # depends on and which relative x, y alone do not tell on a curve.
    "observation": {
        "type": "Kinematics",
        "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h", "lat_off", "ang_off"],
    },
    # Steering only, like the stock ContinuousAction, in five values over +-45 degrees: 22.5-degree steps
    # follow the tightest (15 m) curve by alternating, and few actions keep DQN's exploration short.
    "action": {"type": "DiscreteAction", "longitudinal": False, "lateral": True, "actions_per_axis": 5},
}


class RacetrackScenario(Scenario):
    name = "racetrack"
    env_ids = ("racetrack-v0",)
    default_config: ClassVar[dict[str, Any]] = DEFAULT_CONFIG
    action_types = ("DiscreteAction", "ContinuousAction")
    action_note = (
        "DiscreteAction is highway-env's quantised ContinuousAction, for discrete learners; the racetrack has "
        "no meta-actions"
    )
    baselines = ("random", "idm")
    success = "still on the track, uncrashed, at the time limit"

    @classmethod
    def validate(cls, config: dict[str, Any]) -> None:
        per_axis = config["action"].get("actions_per_axis", 3)
        if config["action"]["type"] == "DiscreteAction" and (
            isinstance(per_axis, bool) or not isinstance(per_axis, int) or per_axis < 3 or per_axis % 2 == 0
        ):
            raise ConfigError(
                "action.actions_per_axis must be an odd integer >= 3 (so that straight ahead is an action), "
                f"got {per_axis!r}"
            )
        other = config["other_vehicles"]
        if isinstance(other, bool) or not isinstance(other, int) or other < 0:
            raise ConfigError(f"other_vehicles must be an integer >= 0, got {other!r}")

    # ---- construction and stepping ---------------------------------------------------------------------------

    def prepare(self) -> None:
        # A bound method (not a closure), so that a deep copy of the env rebinds it to the copied env.
        self.core._make_vehicles = self._make_vehicles

    def _make_vehicles(self) -> None:
        """highway-env's ``_make_vehicles``, then agents 1.. drawn again where placed off the road or too close."""
        core = self.core
        type(core)._make_vehicles(core)
        road = core.road
        vehicle_class = core.action_type.vehicle_class
        for index in range(1, len(core.controlled_vehicles)):
            vehicle = core.controlled_vehicles[index]
            for _ in range(SPAWN_ATTEMPTS):
                if vehicle.on_road and all(
                    other is vehicle or np.linalg.norm(other.position - vehicle.position) >= SPAWN_CLEARANCE
                    for other in road.vehicles
                ):
                    break
                lane_index = road.network.random_lane_index(core.np_random)
                length = road.network.get_lane(lane_index).length
                replacement = vehicle_class.make_on_lane(
                    road, lane_index, speed=None, longitudinal=core.np_random.uniform(0, length)
                )
                road.vehicles[road.vehicles.index(vehicle)] = replacement
                core.controlled_vehicles[index] = vehicle = replacement
            else:
                raise RuntimeError(
                    f"no free place on the racetrack for agent {index} after {SPAWN_ATTEMPTS} draws: "
                    f"too many vehicles for {SPAWN_CLEARANCE:.0f} m between them"
                )

    def after_step(self) -> None:
        # An agent that left the road is done (terminate_off_road): its vehicle leaves the simulation.
        core = self.core
        if core.config["terminate_off_road"]:
            core.road.vehicles = [
                v for v in core.road.vehicles if v.on_road or all(v is not c for c in core.controlled_vehicles)
            ]

    def idle_action(self) -> Any:
        """Straight ahead (and constant speed): the middle value on every axis (0 on ``ContinuousAction``'s)."""
        action_type = self.core.action_type.agents_action_types[0]
        if not hasattr(action_type, "actions_per_axis"):
            return super().idle_action()
        per_axis = action_type.actions_per_axis
        middle = (per_axis - 1) // 2
        # DiscreteAction's index runs over itertools.product of the axes, the last axis fastest.
        return sum(middle * per_axis**axis for axis in range(action_type.size))

    # ---- per-agent signals -----------------------------------------------------------------------------------

    def continuous_action(self, index: int) -> np.ndarray:
        """Agent ``index``'s last action on ``ContinuousAction``'s [-1, 1] scale (acceleration, then steering)."""
        action_type = self.core.action_type.agents_action_types[index]
        vehicle = self.core.controlled_vehicles[index]
        if not isinstance(vehicle, IDMVehicle):
            return np.asarray(action_type.last_action)
        # A rule-based driver ignores the action it is given: its action is what it applied.
        applied = []
        if action_type.longitudinal:
            applied.append(utils.lmap(vehicle.action["acceleration"], action_type.acceleration_range, [-1, 1]))
        if action_type.lateral:
            applied.append(utils.lmap(vehicle.action["steering"], action_type.steering_range, [-1, 1]))
        return np.clip(np.array(applied, dtype=float), -1, 1)

    def agent_reward(self, index: int, action: Any) -> float:
        with self.as_ego(index):
            return float(self.core._reward(self.continuous_action(index)))

    # ---- baselines -------------------------------------------------------------------------------------------

    def rule_based_vehicle(self, vehicle: Any) -> Any:
        """highway-env's IDM/MOBIL driver in ``vehicle``'s state, following the lanes at its current speed."""
        return lane_following_idm(vehicle, vehicle.speed)
