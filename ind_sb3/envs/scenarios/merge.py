"""merge-v0: a two-lane highway with an access ramp; N learning vehicles on the highway and on the ramp.

highway-env's ``MergeEnv`` spawns one ego vehicle (its ``_make_vehicles`` sets ``env.vehicle``, which replaces
``controlled_vehicles``; HighwayEnv issue #551) and computes reward and termination for it alone. Here
:meth:`MergeScenario.prepare` binds an N-agent ``_make_vehicles`` on the env instance:

* **Spawn layout** (:data:`SPAWN_SLOTS`, taken in order): agent 0 is the stock ego (right lane, 30 m, 30 m/s);
  then the ramp (80 m, 20 m/s, 30 m behind the stock merging car), the left lane at 45 m, the ramp at 50 m, the
  right lane at 110 m, the left lane at 125 m, the ramp at 20 m and the right lane at 140 m. Highway agents are
  staggered by 15 m between the lanes, never side by side, so that one lane change at spawn does not end two
  agents, and keep 15 m (centre to centre) from the zones the stock traffic is drawn in (uniform within 5 m of
  5, 70 and 90 m, on either lane); ramp agents are 30 m from each other and from the merging car. The traffic is
  highway-env's own (three cars on the highway, one on the ramp), drawn with the same random numbers; a traffic
  car that would start within ``spawn_clearance`` (10 m) of a controlled vehicle is left out (its random numbers
  are still drawn, so the rest of the scene stays the stock one). With one agent the scene is exactly the stock
  one.
* **Reward**: ``MergeEnv._reward`` with the agent's vehicle in the ego slot and its own action: speed in
  ``reward_speed_range``, lane index (the ramp's merging section counts as lane 2), collision, lane change
  (``lane_change_reward``) and the altruistic ``merging_speed_reward`` (how much slower than their target speed
  the vehicles on the ramp's merging section drive, the agents on it included), normalised to [0, 1] over
  ``[collision + merging_speed, high_speed + right_lane]``.
* **Termination**: ``MergeEnv._is_terminated`` for the agent's vehicle: a crash, or passing x = 370 m (60 m
  past the end of the merging section), where the stock episode ends.
* **Truncation**: highway-env's merge has no time limit (its ``_is_truncated`` is False; every vehicle drives at
  20 m/s or more and reaches x = 370 m within 18 s); ``duration`` adds one, for vehicles that stop (IDM queues,
  custom target speeds).
* **Success**: the agent passed x = 370 m uncrashed, i.e. it got through the merge (from the ramp: merged; from
  the highway: let the ramp traffic in, or passed it, without a collision). Being stopped by the time limit is
  not a success.
"""

from __future__ import annotations

from typing import Any, ClassVar

from highway_env import utils

from ind_sb3.envs.scenarios.base import Scenario, SpawnSlot

#: The stock episode ends once the ego's x passes this (``MergeEnv._is_terminated``) [m].
END_OF_MERGE_X = 370.0

_MAIN_SPEED = 30.0  # the stock ego's speed: the top of the meta-actions' speeds, as the highway traffic drives
_RAMP_SPEED = 20.0  # the stock merging car's speed: it has to accelerate to merge

#: Where the controlled vehicles start, in agent order (agent 0 is the stock ego).
SPAWN_SLOTS: tuple[SpawnSlot, ...] = (
    SpawnSlot(("a", "b", 1), 30.0, _MAIN_SPEED),
    SpawnSlot(("j", "k", 0), 80.0, _RAMP_SPEED),
    SpawnSlot(("a", "b", 0), 45.0, _MAIN_SPEED),
    SpawnSlot(("j", "k", 0), 50.0, _RAMP_SPEED),
    SpawnSlot(("a", "b", 1), 110.0, _MAIN_SPEED),
    SpawnSlot(("a", "b", 0), 125.0, _MAIN_SPEED),
    SpawnSlot(("j", "k", 0), 20.0, _RAMP_SPEED),
    SpawnSlot(("a", "b", 1), 140.0, _MAIN_SPEED),
)

DEFAULT_CONFIG: dict[str, Any] = {
    # Three agents: one in each highway lane (staggered) and one on the ramp, so merging is negotiated between
    # learners.
    "controlled_vehicles": 3,
    # A time limit the stock merge lacks [s]: the slowest full run (ramp, 20 m/s from 20 m) takes 17.5 s, so
    # only vehicles that stop are cut off; it also bounds max_episode_steps (25 decisions at 1 Hz).
    "duration": 25,
    # highway-env's own per-agent observation (Kinematics: presence, x, y, vx, vy of the 5 nearest, relative)
    # and discrete meta-actions (target speeds 20, 25, 30 m/s) are kept: the merge task as the library defines it.
}


class MergeScenario(Scenario):
    name = "merge"
    env_ids = ("merge-v0",)
    default_config: ClassVar[dict[str, Any]] = DEFAULT_CONFIG
    success = "passed the end of the merge (x > 370 m) uncrashed"
    spawn_slots = SPAWN_SLOTS

    def make_traffic(self) -> None:
        """The stock traffic, draw for draw (``MergeEnv._make_vehicles`` after its ego)."""
        core = self.core
        road = core.road
        other_vehicles_type = utils.class_from_path(core.config["other_vehicles_type"])
        for position, speed in [(90.0, 29.0), (70.0, 31.0), (5.0, 31.5)]:
            lane = road.network.get_lane(("a", "b", core.np_random.integers(2)))
            position = lane.position(position + core.np_random.uniform(-5.0, 5.0), 0.0)
            speed += core.np_random.uniform(-1.0, 1.0)
            self.add_traffic(other_vehicles_type(road, position, speed=speed))
        merging_v = other_vehicles_type(road, road.network.get_lane(("j", "k", 0)).position(110.0, 0.0), speed=20.0)
        merging_v.target_speed = 30.0
        self.add_traffic(merging_v)

    def truncated(self) -> bool:
        return bool(self.core.time >= self.core.config["duration"])

    def agent_succeeded(self, index: int, terminated: bool, truncated: bool) -> bool:
        vehicle = self.core.controlled_vehicles[index]
        return terminated and not bool(vehicle.crashed) and bool(vehicle.position[0] > END_OF_MERGE_X)
