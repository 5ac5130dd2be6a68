"""What a scenario is: one highway-env traffic situation with correct per-agent signals for N learning vehicles.

A :class:`Scenario` subclass says, for its highway-env ids:

* its **default config** for N controlled vehicles (:attr:`Scenario.default_config`, merged over highway-env's
  own ``default_config()``; ``observation`` / ``action`` are *per-agent* configs) and which per-agent action types
  it supports (:attr:`Scenario.action_types`);
* how N controlled vehicles **spawn** (:meth:`Scenario.prepare` may bind N-agent vehicle creation on the instance,
  where highway-env creates a single ego vehicle);
* each agent's **reward**, **termination** and **success** (:meth:`agent_reward`, :meth:`agent_terminated`,
  :meth:`agent_succeeded`), evaluated for that agent's own vehicle;
* what the scenario's own ``step`` does besides the simulation (:meth:`after_step`: e.g. the intersection's
  traffic spawning), because :class:`ind_sb3.env.HighwayMultiAgentEnv` steps the simulation itself rather than
  calling highway-env's ``step`` (whose reward, termination and observation follow vehicle 0 only);
* which **baselines** drive in it (:attr:`baselines`) and how highway-env's IDM/MOBIL driver takes over a
  controlled vehicle (:meth:`rule_based_vehicle`).

A scenario instance lives inside one env (``scenario.core`` is the unwrapped highway-env env). Adding a
scenario is one module in :mod:`ind_sb3.scenarios` that subclasses :class:`Scenario`, plus its entry in
:data:`ind_sb3.scenarios.SCENARIOS` and an experiment YAML.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any, ClassVar

import numpy as np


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
    #: The baselines (names of :data:`ind_sb3.evaluate.BASELINES`) that make sense here.
    baselines: ClassVar[tuple[str, ...]] = ("random", "idle", "slower", "idm")
    #: What "success" means in the scenario's episode records and boards (``success_rate``), for the README.
    success: ClassVar[str] = "still driving, uncrashed, at the time limit"

    def __init__(self, core: Any) -> None:
        self.core = core

    # ---- configuration ---------------------------------------------------------------------------------------

    @classmethod
    def validate(cls, config: dict[str, Any]) -> None:
        """Check the merged config's scenario-specific values; raise :class:`ind_sb3.config.ConfigError`."""

    # ---- construction and stepping ---------------------------------------------------------------------------

    def prepare(self) -> None:
        """Called once after ``gymnasium.make``, before the first reset (bind N-agent spawning here)."""

    def after_step(self) -> None:
        """What the scenario's own ``step`` does after the simulation, observation and reward (default: nothing)."""

    def idle_action(self) -> Any:
        """The action given to agents that are done (their vehicles stay in the simulation)."""
        return self.core.action_type.agents_action_types[0].actions_indexes["IDLE"]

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
        """The discrete meta-actions' top speed (on highway, the reward's full speed)."""
        return float(np.max(self.core.action_type.agents_action_types[0].target_speeds))

    def rule_based_vehicle(self, vehicle: Any) -> Any:
        """highway-env's IDM/MOBIL driver in ``vehicle``'s state, at the meta-actions' top speed."""
        from highway_env.vehicle.behavior import IDMVehicle

        idm = IDMVehicle.create_from(vehicle)
        idm.target_speed = self.top_speed()
        return idm
