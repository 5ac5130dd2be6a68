"""Rules between the policies and the road: a PettingZoo parallel wrapper of :class:`HighwayMultiAgentEnv`.

A rule takes each agent's decision and may drive another one instead; the model keeps the action it chose (its
replay buffer or rollout stores that one), the road sees the rule's, and the agent's info says what the rule did.
The rules are set by the env config's keys (:data:`IND_SB3_ENV_KEYS`, so a run's
``config.yaml`` and its config hash hold them), read into a typed :class:`RulesConfig`, and applied by
:class:`RulesWrapper`, which :func:`ind_sb3.envs.multi_agent.make_env` puts around the env when any rule is on.
The env knows nothing of them: the wrapper changes the joint action before the env's step, and the braking rule
uses the step's one hook before the simulation (:meth:`HighwayMultiAgentEnv.step_joint`).

* ``lane_change_shield`` (:class:`LaneChangeRule`): a lane change into a gap :func:`lane_change_is_safe` refuses
  is driven as IDLE (info ``shielded``); ``lane_change_shield_merges`` also reads the lane beyond the new one.
* ``headway_shield: T`` (:class:`HeadwayRule`): an action that keeps an agent nearer the car ahead than ``T`` s
  (:func:`headway_is_safe`) is driven as SLOWER (info ``braked``); ``headway_shield_anticipate`` reads the closing
  speed at the speed the action heads for; ``headway_shield_stop`` lets such a SLOWER brake below the action set's
  lowest target speed, to the car ahead's (info ``stopped``).

The rules read the road beyond the agent's observation (README: Semantics): exact positions and speeds of the
nearest vehicles ahead and behind in a lane at any distance, and the vehicle's target lane and speed. They need
DiscreteMetaAction's lane-change, SLOWER and FASTER meta-actions: a scenario whose action type has none is
refused in one line (:meth:`RulesConfig.check_actions`). Vehicles that drive themselves
(:meth:`HighwayMultiAgentEnv.replace_controlled_vehicles`, the IDM/MOBIL baseline and partners) make no
decisions: the rules stand aside for them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from pettingzoo.utils import BaseParallelWrapper

from ind_sb3.config import ConfigError
from ind_sb3.envs.road import lane_neighbours, side_lane_index

__all__ = [
    "IND_SB3_ENV_KEYS",
    "SAFE_LANE_CHANGE_GAP",
    "SAFE_LANE_CHANGE_TTC",
    "HeadwayRule",
    "LaneChangeRule",
    "RulesConfig",
    "RulesWrapper",
    "car_ahead_speed",
    "check_rule_keys",
    "fronts_too_near",
    "gap_is_unsafe",
    "headway_is_safe",
    "lane_change_is_safe",
    "rules_label",
    "speed_heading_for",
]


#: ind_sb3's own env keys (highway-env has no such key), with their defaults. A full config holds one only when it
#: is given, so the configs (and config hashes) written before a key existed stay as they were.
#:
#: ``lane_change_shield``: with DiscreteMetaAction, a lane change into an unsafe gap is driven as IDLE
#: (:func:`lane_change_is_safe`), in training and evaluation alike.
#: ``lane_change_shield_merges``: with ``lane_change_shield``, its rule also reads the lane beyond the new one, whose
#: cars may merge into it in the same step.
#: ``headway_shield``: a time to collision [s] (0: off); with DiscreteMetaAction, an action that keeps an agent
#: nearer the car ahead than that is driven as SLOWER (:func:`headway_is_safe`).
#: ``headway_shield_anticipate``: with ``headway_shield``, its rule reads the closing speed at the speed the action
#: heads for (FASTER's next target speed; :func:`speed_heading_for`), not the one now.
#: ``headway_shield_stop``: with ``headway_shield``, a SLOWER that leaves the car ahead too near brakes to that car's
#: speed where it is below SLOWER's (down to a stop behind a wreck; ``RulesWrapper._brake_to_the_car_ahead``).
IND_SB3_ENV_KEYS: dict[str, Any] = {
    "lane_change_shield": False,
    "lane_change_shield_merges": False,
    "headway_shield": 0.0,
    "headway_shield_anticipate": False,
    "headway_shield_stop": False,
}


def rules_label(config: Mapping[str, Any]) -> str:
    """The rules an env config puts between the policies and the road, as a board row's ``rules`` cell.

    One part per rule that is on, in the order the step applies them: ``lane_change`` (``lane_change_shield``),
    ``merges`` (``lane_change_shield_merges``), ``headway<T>`` (``headway_shield: T``), ``anticipate``
    (``headway_shield_anticipate``), ``stop`` (``headway_shield_stop``), joined with ``+``; empty when none is on.

    :param config: An env config (full or partial).
    :returns: E.g. ``lane_change+headway3+anticipate``, or ``""``.
    """
    parts = []
    if config.get("lane_change_shield", False):
        parts.append("lane_change")
    if config.get("lane_change_shield_merges", False):
        parts.append("merges")
    headway = float(config.get("headway_shield", 0.0) or 0.0)
    if headway > 0:
        parts.append(f"headway{headway:g}")
    if config.get("headway_shield_anticipate", False):
        parts.append("anticipate")
    if config.get("headway_shield_stop", False):
        parts.append("stop")
    return "+".join(parts)


def check_rule_keys(merged: Mapping[str, Any], act_type: str, act_cfg: Mapping[str, Any]) -> None:
    """Refuse rule keys of a full env config that are mistyped, lack the rule they refine, or do not fit the
    action type, in one line (:func:`ind_sb3.envs.scenarios.validate_env_config` calls it).

    :raises ConfigError: naming the key and what it takes
    """
    shield = merged.get("lane_change_shield", False)
    if not isinstance(shield, bool):
        raise ConfigError(f"lane_change_shield must be true or false, got {shield!r}")
    if shield and act_type != "DiscreteMetaAction":
        raise ConfigError(
            f"lane_change_shield needs action.type 'DiscreteMetaAction' (its lane changes), got {act_type!r}"
        )
    merges = merged.get("lane_change_shield_merges", False)
    if not isinstance(merges, bool):
        raise ConfigError(f"lane_change_shield_merges must be true or false, got {merges!r}")
    if merges and not shield:
        raise ConfigError("lane_change_shield_merges needs lane_change_shield: true")
    headway = merged.get("headway_shield", 0.0)
    if not isinstance(headway, int | float) or isinstance(headway, bool) or not headway >= 0:
        raise ConfigError(f"headway_shield must be a time to collision in seconds >= 0 (0: off), got {headway!r}")
    if headway and (act_type != "DiscreteMetaAction" or not act_cfg.get("longitudinal", True)):
        raise ConfigError(
            "headway_shield needs action.type 'DiscreteMetaAction' with its SLOWER action (longitudinal), got "
            f"{act_type!r}" + ("" if act_cfg.get("longitudinal", True) else " with longitudinal: false")
        )
    for key in ("headway_shield_anticipate", "headway_shield_stop"):
        value = merged.get(key, False)
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        if value and not headway:
            raise ConfigError(f"{key} needs headway_shield (a time to collision in seconds > 0)")


@dataclasses.dataclass(frozen=True)
class LaneChangeRule:
    """``lane_change_shield``: refuse lane changes into unsafe gaps."""

    merges: bool = False
    """``lane_change_shield_merges``: also read the lane beyond the new one (cars that may merge into it)."""


@dataclasses.dataclass(frozen=True)
class HeadwayRule:
    """``headway_shield``: brake (SLOWER) when the car ahead is too near."""

    ttc: float
    """The time to collision [s] below which the car ahead is too near."""
    anticipate: bool = False
    """``headway_shield_anticipate``: read the closing speed at the speed the action heads for."""
    stop: bool = False
    """``headway_shield_stop``: a SLOWER may brake to the slower car ahead's speed, below the lowest target."""


@dataclasses.dataclass(frozen=True)
class RulesConfig:
    """The rules of an env config, typed: ``None`` for a rule that is off."""

    lane_change: LaneChangeRule | None = None
    headway: HeadwayRule | None = None

    @classmethod
    def from_env(cls, config: Mapping[str, Any]) -> RulesConfig:
        """The rules an env config's keys turn on (keys absent: off)."""
        headway = float(config.get("headway_shield", 0.0) or 0.0)
        return cls(
            lane_change=LaneChangeRule(bool(config.get("lane_change_shield_merges", False)))
            if config.get("lane_change_shield", False)
            else None,
            headway=HeadwayRule(
                headway,
                bool(config.get("headway_shield_anticipate", False)),
                bool(config.get("headway_shield_stop", False)),
            )
            if headway > 0
            else None,
        )

    @property
    def any(self) -> bool:
        """Whether any rule is on."""
        return self.lane_change is not None or self.headway is not None

    def check_actions(self, action_names: Mapping[int, str], where: str) -> None:
        """Refuse rules whose meta-actions the action type lacks, in one line.

        :param action_names: index -> meta-action name of the agents' action type (empty: not meta-actions)
        :param where: the env id, for the message
        :raises ConfigError: naming the rule and what it needs
        """
        names = set(action_names.values())
        needs = []
        if self.lane_change is not None and not {"LANE_LEFT", "LANE_RIGHT"} <= names:
            needs.append(("lane_change_shield", "LANE_LEFT and LANE_RIGHT"))
        if self.headway is not None and not {"SLOWER", "FASTER"} <= names:
            needs.append(("headway_shield", "SLOWER and FASTER"))
        if needs:
            rule, actions = needs[0]
            raise ConfigError(
                f"{rule} needs DiscreteMetaAction's {actions} meta-actions; {where}'s action type has "
                + (", ".join(sorted(names)) if names else "no meta-actions")
                + " (turn the rule off, or use the lateral and longitudinal meta-actions)"
            )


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


class RulesWrapper(BaseParallelWrapper):
    """The rules of :class:`RulesConfig` between the policies and a :class:`HighwayMultiAgentEnv` (module docstring).

    Everything else (``core``, ``scenario``, ``possible_agents``, ``replace_controlled_vehicles`` ...) is the env's.

    :param env: the env
    :param rules: the rules (default: the env config's, :meth:`RulesConfig.from_env`)
    :raises ConfigError: for rules the env's action type cannot take
    """

    def __init__(self, env: Any, rules: RulesConfig | None = None) -> None:
        super().__init__(env)
        self.rules = RulesConfig.from_env(env.env_config) if rules is None else rules
        names = dict(getattr(env.core.action_type.agents_action_types[0], "actions", {}))
        self.rules.check_actions(names, env.env_id)
        #: The side (``"left"`` / ``"right"``) of each lane-change action index.
        self._lane_sides = {i: n.removeprefix("LANE_").lower() for i, n in names.items() if n.startswith("LANE_")}
        indices = {n: i for i, n in names.items()}
        self._idle_action = env.scenario.idle_action()
        self._slower_action, self._faster_action = indices.get("SLOWER"), indices.get("FASTER")
        n_agents = len(env.possible_agents)
        #: Per agent, what the rules did to its last action.
        self._shielded, self._braked, self._stopped = [False] * n_agents, [False] * n_agents, [False] * n_agents

    def _info(self, index: int) -> dict[str, bool]:
        """The rules' keys of an agent's info: one per rule that is on."""
        headway = self.rules.headway
        return {
            **({"shielded": self._shielded[index]} if self.rules.lane_change is not None else {}),
            **({"braked": self._braked[index]} if headway is not None else {}),
            **({"stopped": self._stopped[index]} if headway is not None and headway.stop else {}),
        }

    def _with_info(self, infos: Mapping[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        index = {agent: i for i, agent in enumerate(self.env.possible_agents)}
        return {agent: {**info, **self._info(index[agent])} for agent, info in infos.items()}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        n_agents = len(self.env.possible_agents)
        self._shielded, self._braked, self._stopped = [False] * n_agents, [False] * n_agents, [False] * n_agents
        return observations, self._with_info(infos)

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        env = self.env
        joint = env.joint_action(actions)
        # The rules act on the policies' decisions; vehicles that drive themselves (IDM/MOBIL) make none.
        itself = [env.drives_itself(agent) for agent in env.possible_agents]
        if self.rules.lane_change is not None:
            joint = self._shield_lane_changes(joint, itself, self.rules.lane_change)
        headway = self.rules.headway
        if headway is not None:
            joint = self._shield_headway(joint, itself, headway)
        hook = None
        if headway is not None and headway.stop and not all(itself):

            def hook(applied: tuple) -> None:
                self._brake_to_the_car_ahead(applied, itself, headway)

        observations, rewards, terminations, truncations, infos = env.step_joint(joint, hook)
        return observations, rewards, terminations, truncations, self._with_info(infos)

    def _shield_lane_changes(self, joint: tuple, itself: list[bool], rule: LaneChangeRule) -> tuple:
        """``lane_change_shield``: each lane change into a gap :func:`lane_change_is_safe` refuses becomes IDLE."""
        core = self.env.core
        shielded = []
        for i, (action, vehicle) in enumerate(zip(joint, core.controlled_vehicles, strict=True)):
            side = None if itself[i] else self._lane_sides.get(action)
            self._shielded[i] = side is not None and not lane_change_is_safe(core, vehicle, side, rule.merges)
            shielded.append(self._idle_action if self._shielded[i] else action)
        return tuple(shielded)

    def _shield_headway(self, joint: tuple, itself: list[bool], rule: HeadwayRule) -> tuple:
        """``headway_shield``: an action that keeps an agent too near the car ahead (:func:`headway_is_safe`)
        becomes SLOWER."""
        core = self.env.core
        braked = []
        for i, (action, vehicle) in enumerate(zip(joint, core.controlled_vehicles, strict=True)):
            side = self._lane_sides.get(action)
            speed = speed_heading_for(vehicle, action == self._faster_action) if rule.anticipate else None
            self._braked[i] = (
                not itself[i]
                and action != self._slower_action
                and not headway_is_safe(core, vehicle, rule.ttc, side, speed)
            )
            braked.append(self._slower_action if self._braked[i] else action)
        return tuple(braked)

    def _brake_to_the_car_ahead(self, joint: tuple, itself: list[bool], rule: HeadwayRule) -> None:
        """``headway_shield_stop``, the step's hook: after the actions are applied, each agent driven as SLOWER (its
        own choice or the headway rule's) whose car ahead is still too near under the rule (:func:`headway_is_safe`
        at the speeds now) and slower than SLOWER's target speed targets that car's speed instead (0 at the least).

        A meta-action vehicle cannot brake below the lowest of its ``target_speeds`` (20 m/s by default), so a
        standing wreck ahead was out of the rule's reach. The next decision's action sets the target again
        (IDLE keeps it, FASTER / SLOWER move from the speed reached); the agent's info says ``stopped``.
        """
        core = self.env.core
        for i, (action, vehicle) in enumerate(zip(joint, core.controlled_vehicles, strict=True)):
            slower = action == self._slower_action and not itself[i]
            ahead = car_ahead_speed(core, vehicle, rule.ttc) if slower else None
            self._stopped[i] = ahead is not None and not vehicle.crashed and bool(ahead < vehicle.target_speed)
            if ahead is not None and self._stopped[i]:
                vehicle.target_speed = max(0.0, ahead)
