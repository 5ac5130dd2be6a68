"""highway-v0 / highway-fast-v0: a straight multi-lane highway in dense traffic, the paper's scenario.

highway-env computes reward and termination for controlled vehicle 0 only (HighwayEnv issue #597); here every
agent gets ``HighwayEnv._reward`` / ``_is_terminated`` with its own vehicle in the ego slot (the base class's
default), so each agent gets exactly the formula (coefficients, normalisation, on-road factor) vehicle 0 gets.
An agent is done when it crashes (or leaves the road with ``offroad_terminal``); success is driving uncrashed
to the time limit.

Actions: the paper's ``DiscreteMetaAction``, or highway-env's ``ContinuousAction`` (throttle and steering by
default; ``longitudinal`` / ``lateral`` switch either off) for continuous learners. highway's reward has no
action term, so each agent's reward is its own vehicle's whatever the action type; with ``ContinuousAction`` the
right-lane term reads the lane the vehicle is in (highway-env's, for a vehicle with no target lane), and the
IDM baseline drives at the top of ``reward_speed_range`` (30 m/s, the meta-actions' top speed).
"""

from __future__ import annotations

from typing import Any, ClassVar

from ind_sb3.config import ConfigError
from ind_sb3.envs.scenarios.base import Scenario

#: The paper's setup (Abi Hana, "Multi-Agent RL Benchmark on Highway Environment"): 3 autonomous vehicles among
#: 10 human-driven ones at density 5, Kinematics observation with the heading feature, discrete meta-actions.
DEFAULT_CONFIG: dict[str, Any] = {
    "controlled_vehicles": 3,
    "vehicles_count": 10,
    "vehicles_density": 5,
    "observation": {
        "type": "Kinematics",
        "features": ["presence", "x", "y", "vx", "vy", "cos_h"],
    },
    "action": {"type": "DiscreteMetaAction"},
}


class HighwayScenario(Scenario):
    name = "highway"
    env_ids = ("highway-v0", "highway-fast-v0")
    default_config: ClassVar[dict[str, Any]] = DEFAULT_CONFIG
    action_types = ("DiscreteMetaAction", "ContinuousAction")

    @classmethod
    def validate(cls, config: dict[str, Any]) -> None:
        for key in ("vehicles_count", "lanes_count"):
            value = config.get(key)
            low = 0 if key == "vehicles_count" else 1
            if not isinstance(value, int | float) or isinstance(value, bool) or value < low:
                raise ConfigError(f"{key} must be a number >= {low}, got {value!r}")
        if not isinstance(config["vehicles_density"], int | float) or config["vehicles_density"] <= 0:
            raise ConfigError(f"vehicles_density must be a number > 0, got {config['vehicles_density']!r}")
