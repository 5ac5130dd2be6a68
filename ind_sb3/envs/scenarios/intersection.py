"""intersection-v0: a four-way crossing with priorities, every agent entering from its own side.

highway-env's ``IntersectionEnv`` rewards the *mean* over the controlled vehicles and ends the episode for all
of them as soon as one crashes. Here each agent gets highway-env's per-vehicle signals for its own vehicle:

* **spawning**: highway-env's own N-vehicle spawning, controlled vehicle ``i`` on entry ``o{i % 4}``, so at most
  four agents (one per entry; a fifth would start on top of the first). With ``destination: None`` each agent
  drives to an exit drawn uniformly among the three other sides; highway-env draws ``o1``-``o3`` whatever the
  entry, and an agent whose exit is its own entry (a U-turn the road has no lane for) gets one of the other
  three instead;
* **reward**: ``IntersectionEnv._agent_reward(action, vehicle)`` (collision, high speed, ``arrived_reward`` once
  arrived, times on-road);
* **termination**: ``IntersectionEnv._agent_is_terminal(vehicle)``, a crash or an arrival (25 m into any exit
  lane), or leaving the road with ``offroad_terminal``: an agent is done when it arrives, so it earns
  ``arrived_reward`` once, on its last step (highway-env keeps paying it every step to an arrived vehicle
  while the others drive). Arrived and crashed vehicles stay in the simulation;
* **success**: arriving uncrashed before the time limit;
* **traffic**: after every step, highway-env's ``step`` removes traffic leaving the map and spawns a new
  vehicle with ``spawn_probability``; :meth:`IntersectionScenario.after_step` does the same, after the
  observations and rewards as in the stock ``step``;
* **traffic model**: highway-env's ``_make_vehicles`` sets ``DISTANCE_WANTED`` and the comfort accelerations on
  the class ``other_vehicles_type`` names, by default ``IDMVehicle`` itself, which would change every highway
  run in the same process afterwards. The scenario's traffic is :class:`IntersectionIDMVehicle`, a subclass
  that takes those settings alone (same values, same trajectories);
* **baselines**: random, idle (keep speed), slower (brake to a stop), idm (highway-env's IDM driver with the
  traffic's settings, on the agent's own route, yielding by the road's priorities as the traffic does).
"""

from __future__ import annotations

from typing import Any, ClassVar

from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.config import ConfigError
from ind_sb3.envs.scenarios.base import Scenario

#: Entries (and exits) of the crossing: ``o0`` south, ``o1`` west, ``o2`` north, ``o3`` east.
ENTRIES = 4


class IntersectionIDMVehicle(IDMVehicle):
    """highway-env's IDM driver as the intersection's traffic: the class ``IntersectionEnv`` reconfigures.

    ``IntersectionEnv._make_vehicles`` sets these class attributes on ``other_vehicles_type`` at every reset;
    they are set here too so that the class is what the intersection makes of it from the start.
    """

    DISTANCE_WANTED = 7  # low jam distance: queues at the crossing stay compact
    COMFORT_ACC_MAX = 6
    COMFORT_ACC_MIN = -3


DEFAULT_CONFIG: dict[str, Any] = {
    # Three learners from three sides (south, west, north): every pair of them can meet in the crossing.
    "controlled_vehicles": 3,
    # Each agent draws its own exit (left turn, straight or right turn), so a policy must handle all three;
    # highway-env's default "o1" would send every agent west, and the west agent nowhere.
    "destination": None,
    # The intersection's reconfigured IDM in a class of its own (see the module docstring). Its import path is
    # recorded in every intersection run's env config, hence in the config hashes of the intersection board's
    # rows: moving this module re-identifies every row of that board.
    "other_vehicles_type": f"{__name__}.IntersectionIDMVehicle",
    # The intersection's own Kinematics defaults (15 vehicles, absolute coordinates over +-100 m, heading
    # cosine and sine) are kept: crossing traffic arrives from every direction, and the CNN sees all of it.
    "observation": {"type": "Kinematics"},
    # highway-env's default: speed control only (SLOWER, IDLE, FASTER over target speeds 0, 4.5, 9 m/s), the
    # route does the steering.
    "action": {"type": "DiscreteMetaAction"},
}


class IntersectionScenario(Scenario):
    name = "intersection"
    env_ids = ("intersection-v0",)
    default_config: ClassVar[dict[str, Any]] = DEFAULT_CONFIG
    success = "arrived at its exit, uncrashed, before the time limit"

    @classmethod
    def validate(cls, config: dict[str, Any]) -> None:
        if config["controlled_vehicles"] > ENTRIES:
            raise ConfigError(
                f"controlled_vehicles must be at most {ENTRIES} on intersection-v0 (one agent per entry; more "
                f"would spawn on top of each other), got {config['controlled_vehicles']}"
            )
        destination = config["destination"]
        exits = [f"o{k}" for k in range(ENTRIES)]
        if destination is not None and destination not in exits:
            raise ConfigError(
                f"destination must be null (a random exit per agent) or one of {', '.join(exits)}, got {destination!r}"
            )
        probability = config["spawn_probability"]
        if isinstance(probability, bool) or not isinstance(probability, int | float) or not 0 <= probability <= 1:
            raise ConfigError(f"spawn_probability must be a number in [0, 1], got {probability!r}")

    # ---- construction and stepping ---------------------------------------------------------------------------

    def prepare(self) -> None:
        # A bound method (not a closure), so that a deep copy of the env rebinds it to the copied env.
        self.core._make_vehicles = self._make_vehicles

    def _make_vehicles(self, n_vehicles: int = 10) -> None:
        """highway-env's ``_make_vehicles``, then every agent after the first gets an exit other than its entry.

        Agent 0 enters from ``o0``, for which highway-env's draw among ``o1``-``o3`` is already uniform over the
        other sides: one agent is the stock env, random draws included.
        """
        core = self.core
        type(core)._make_vehicles(core, n_vehicles)
        fixed = core.config["destination"]
        for index, vehicle in enumerate(core.controlled_vehicles):
            entry = index % ENTRIES
            if index == 0 or (fixed is not None and fixed != f"o{entry}"):
                continue
            exit_side = (entry + int(core.np_random.integers(1, ENTRIES))) % ENTRIES
            vehicle.plan_route_to(f"o{exit_side}")

    def after_step(self) -> None:
        # IntersectionEnv.step: traffic leaving the map is removed, then a new vehicle may enter.
        self.core._clear_vehicles()
        self.core._spawn_vehicle(spawn_probability=self.core.config["spawn_probability"])

    # ---- per-agent signals -----------------------------------------------------------------------------------

    def agent_reward(self, index: int, action: Any) -> float:
        return float(self.core._agent_reward(action, self.core.controlled_vehicles[index]))

    def agent_terminated(self, index: int) -> bool:
        vehicle = self.core.controlled_vehicles[index]
        # IntersectionEnv._is_terminated for this vehicle alone: its crash or arrival, or off-road if asked.
        offroad = bool(self.core.config["offroad_terminal"]) and not vehicle.on_road
        return bool(self.core._agent_is_terminal(vehicle)) or offroad

    def agent_succeeded(self, index: int, terminated: bool, truncated: bool) -> bool:
        vehicle = self.core.controlled_vehicles[index]
        return terminated and bool(self.core.has_arrived(vehicle)) and not vehicle.crashed

    def agent_info(self, index: int) -> dict[str, Any]:
        return {"arrived": bool(self.core.has_arrived(self.core.controlled_vehicles[index]))}

    # ---- baselines -------------------------------------------------------------------------------------------

    def rule_based_vehicle(self, vehicle: Any) -> Any:
        """The traffic's IDM driver in ``vehicle``'s state and on its route, at the meta-actions' top speed."""
        idm = IntersectionIDMVehicle.create_from(vehicle)
        idm.target_speed = self.top_speed()
        return idm
