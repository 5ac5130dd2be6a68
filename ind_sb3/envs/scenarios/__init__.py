"""The scenario registry: every highway-env traffic situation ind_sb3 drives, one module each.

:data:`SCENARIOS` maps a scenario name to its :class:`~ind_sb3.envs.scenarios.base.Scenario` class;
:func:`scenario_class` finds the scenario of a highway-env id; :func:`validate_env_config` builds and checks the
full env config of an id. See :mod:`ind_sb3.envs.scenarios.base` for what a scenario defines.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Mapping
from typing import Any

import gymnasium
import yaml

from ind_sb3.config import ConfigError, check_keys, closest, deep_merge
from ind_sb3.envs.observation import KINEMATICS_FEATURES
from ind_sb3.envs.rules import IND_SB3_ENV_KEYS, check_rule_keys
from ind_sb3.envs.scenarios.base import Scenario
from ind_sb3.envs.scenarios.highway import HighwayScenario
from ind_sb3.envs.scenarios.intersection import IntersectionScenario
from ind_sb3.envs.scenarios.merge import MergeScenario
from ind_sb3.envs.scenarios.racetrack import RacetrackScenario
from ind_sb3.envs.scenarios.roundabout import RoundaboutScenario

__all__ = [
    "ACTION_SPACE_KINDS",
    "SCENARIOS",
    "action_space_kind",
    "env_ids",
    "road_hash",
    "scenario_class",
    "scenario_name",
    "validate_env_config",
]

#: name -> scenario class; adding a scenario is one module and one entry here.
SCENARIOS: dict[str, type[Scenario]] = {
    cls.name: cls
    for cls in (HighwayScenario, IntersectionScenario, MergeScenario, RoundaboutScenario, RacetrackScenario)
}


#: The per-agent action types of highway-env a scenario may take -> the kind of action space each gives the learners
#: (``discrete``: gymnasium ``Discrete``, ``continuous``: ``Box``; the kinds of
#: :data:`ind_sb3.learners.algorithms.ACTION_SPACES`).
ACTION_SPACE_KINDS: dict[str, str] = {
    "DiscreteMetaAction": "discrete",
    "DiscreteAction": "discrete",
    "ContinuousAction": "continuous",
}


def action_space_kind(config: Mapping[str, Any]) -> str:
    """``discrete`` or ``continuous``: the kind of action space a full env config gives every agent."""
    return ACTION_SPACE_KINDS[str(config["action"]["type"])]


def env_ids() -> tuple[str, ...]:
    """Every highway-env id some scenario drives, in registry order."""
    return tuple(env_id for cls in SCENARIOS.values() for env_id in cls.env_ids)


def scenario_class(env_id: str) -> type[Scenario]:
    """The scenario that drives ``env_id``; :class:`ConfigError` naming the accepted ids otherwise."""
    for cls in SCENARIOS.values():
        if env_id in cls.env_ids:
            return cls
    accepted = env_ids()
    raise ConfigError(f"unknown env id {env_id!r}{closest(env_id, accepted)}; accepted: " + ", ".join(accepted))


def scenario_name(env_id: str) -> str:
    """Name of the scenario that drives ``env_id`` (its key in :data:`SCENARIOS`)."""
    return scenario_class(env_id).name


def _env_class(env_id: str) -> Any:
    import highway_env  # noqa: F401  (registers the highway-env ids)

    entry_point = gymnasium.spec(env_id).entry_point
    module_name, class_name = str(entry_point).split(":")
    module = __import__(module_name, fromlist=[class_name])
    return getattr(module, class_name)


def _init_params(cls: type) -> set[str]:
    params: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" in vars(klass):
            params |= {
                p for p in inspect.signature(vars(klass)["__init__"]).parameters if p not in ("self", "env", "kwargs")
            }
    return params


def _merge_typed(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`deep_merge`, except that an ``observation`` / ``action`` of another type replaces the base's."""
    base = dict(base)
    for key in ("observation", "action"):
        given, default = update.get(key), base.get(key)
        if (
            isinstance(given, Mapping)
            and isinstance(default, Mapping)
            and given.get("type", default.get("type")) != default.get("type")
        ):
            base[key] = {}
    return deep_merge(base, update)


def road_hash(env_id: str, config: Mapping[str, Any]) -> str:
    """A short hash of the road a policy is evaluated on: the env id and the full env config without what only
    changes what the agents see (``observation``) and without the rules (:data:`IND_SB3_ENV_KEYS`, shown apart by
    :func:`rules_label`).

    Two board rows with equal road hashes and equal rules were scored on the same task, whatever their
    observations: the rows a ranking may compare.

    :param env_id: The highway-env id.
    :param config: The full env config (:func:`validate_env_config`'s result, as a run's ``config.yaml`` holds it).
    :returns: 12 hex digits.
    """
    road = {k: v for k, v in config.items() if k != "observation" and k not in IND_SB3_ENV_KEYS}
    text = yaml.safe_dump({"env_id": env_id, "env": road}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def validate_env_config(env_id: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """Merge ``config`` over the scenario's defaults and reject unknown keys with the closest valid ones.

    highway-env itself silently ignores unknown keys, so a typo such as ``vehicle_density`` would otherwise run
    the default traffic without a word.

    :param env_id: a highway-env id of a registered scenario
    :param config: highway-env config deltas (``observation`` / ``action`` are per-agent configs)
    :return: the full highway-env config (every key of the env's ``default_config()``)
    """
    scenario = scenario_class(env_id)
    env_cls = _env_class(env_id)
    # A scenario may add keys its highway-env class lacks (merge-v0 has no ``duration``).
    check_keys(config, {**env_cls.default_config(), **scenario.default_config, **IND_SB3_ENV_KEYS}, f"{env_id} config")
    merged = _merged_config(env_cls.default_config(), scenario, config)
    act_type = _checked_types(env_id, scenario, merged)
    act_cfg = merged["action"]  # as merged: the rule checks read it before the keys highway-env ignores are dropped
    _filter_per_agent_configs(merged, scenario, config, act_type)
    unknown = set(merged["observation"].get("features", [])) - set(KINEMATICS_FEATURES)
    if unknown:
        name = sorted(unknown)[0]
        raise ConfigError(
            f"unknown observation feature {name!r}{closest(name, KINEMATICS_FEATURES)}; accepted: "
            + ", ".join(KINEMATICS_FEATURES)
        )
    n = merged["controlled_vehicles"]
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(f"controlled_vehicles (agents) must be an integer >= 1, got {n!r}")
    duration = merged.get("duration")
    if not isinstance(duration, int | float) or isinstance(duration, bool) or duration < 1:
        raise ConfigError(f"duration must be a number >= 1, got {duration!r}")
    check_rule_keys(merged, act_type, act_cfg)
    for key, default in IND_SB3_ENV_KEYS.items():
        if merged.get(key, default) == default:
            merged.pop(key, None)  # as if not given: the same config as before the key existed
    scenario.validate(merged)
    return merged


def _merged_config(stock: dict[str, Any], scenario: type[Scenario], config: Mapping[str, Any]) -> dict[str, Any]:
    """``config`` over the scenario's defaults over the env id's own (``stock``).

    The id's own per-agent observation/action defaults apply only while their type is kept (racetrack's
    OccupancyGrid options are no Kinematics options); a type the scenario replaced but the config asks for again
    gets the id's own options back (racetrack's ContinuousAction steers only, as highway-env's racetrack does).
    """
    base = _merge_typed(stock, scenario.default_config)
    for key in ("observation", "action"):
        asked = config.get(key)
        if (
            isinstance(asked, Mapping)
            and asked.get("type", base[key].get("type")) != base[key].get("type")
            and asked.get("type") == stock[key].get("type")
        ):
            base[key] = dict(stock[key])
    return _merge_typed(base, config)


def _checked_types(env_id: str, scenario: type[Scenario], merged: Mapping[str, Any]) -> str:
    """Refuse an observation other than Kinematics and an action type the scenario does not drive; returns the
    action type."""
    obs_cfg, act_cfg = merged["observation"], merged["action"]
    if not isinstance(obs_cfg, Mapping) or obs_cfg.get("type") != "Kinematics":
        raise ConfigError(
            "observation.type must be 'Kinematics' (the per-agent observation; ind_sb3 wraps it for "
            f"every agent), got {obs_cfg.get('type') if isinstance(obs_cfg, Mapping) else obs_cfg!r}"
        )
    act_type = act_cfg.get("type") if isinstance(act_cfg, Mapping) else act_cfg
    if act_type not in scenario.action_types:
        raise ConfigError(
            f"action.type must be {' or '.join(repr(t) for t in scenario.action_types)} on {env_id} (the "
            f"per-agent action; ind_sb3 wraps it for every agent), got {act_type!r}"
            + (f"; {scenario.action_note}" if scenario.action_note else "")
        )
    return str(act_type)


def _filter_per_agent_configs(
    merged: dict[str, Any], scenario: type[Scenario], config: Mapping[str, Any], act_type: str
) -> None:
    """Check the observation's and the action's keys against the highway-env classes that take them.

    Keys of the id's own defaults that highway-env ignores (intersection's "flatten") are dropped, so that the full
    config is valid input again; those given by the scenario or the user are checked.
    """
    from highway_env.envs.common import action as action_module
    from highway_env.envs.common.observation import KinematicObservation

    action_class = getattr(action_module, act_type)
    given = _merge_typed(scenario.default_config, config)
    for key, accepted in (
        ("observation", _init_params(KinematicObservation) | {"type"}),
        ("action", _init_params(action_class) | {"type"}),
    ):
        merged[key] = {k: v for k, v in merged[key].items() if k in accepted or k in given.get(key, {})}
        check_keys(merged[key], accepted, key)
