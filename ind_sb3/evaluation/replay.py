"""Replaying an evaluation episode step by step: what each agent had around it, what it chose, how it ended.

A replay runs :func:`ind_sb3.evaluation.loop.evaluate_policy` over an evaluation's seeds in the same order with a
:class:`StepTrace` watching, so episode ``e`` of evaluation seed ``s`` is the very episode ``evaluate`` recorded in
``eval.csv``: the same scene, actions and outcome (the earlier episodes are replayed too, so a policy that draws
from a generator, such as ``random``, draws the same numbers).

Each trace row is one agent's decision (:data:`TRACE_COLUMNS`): the state it chose in (lane, speed, target speed,
the nearest vehicle or object ahead in its lane with the bumper-to-bumper gap, the closing speed and the time to
collision, the nearest one behind, and the gaps ahead and behind in the lanes beside it), the action, then the
step's reward and whether it crashed, into what and where (:func:`ind_sb3.envs.multi_agent.crash_partner`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ind_sb3.config import EVAL_SEED_STRIDE, ConfigError, evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, road_object_kind
from ind_sb3.envs.road import lane_neighbours, side_lane_index
from ind_sb3.envs.rules import SAFE_LANE_CHANGE_GAP, SAFE_LANE_CHANGE_TTC, gap_is_unsafe
from ind_sb3.evaluation.loop import DEFAULT_EVAL_EPISODES, evaluate_policy
from ind_sb3.evaluation.policies import Policy
from ind_sb3.results.metrics import EpisodeRecord

TRACE_COLUMNS = (
    "episode",  # the evaluation's episode index (eval.csv's)
    "seed",  # the env seed of the episode
    "step",  # the agent's decision, from 1 (its row's state is the one before the step)
    "time_s",  # simulated time of the decision
    "agent",
    "action",  # the action's name (DiscreteMetaAction), its values (continuous), or the driver that ignores it
    "shielded",  # with lane_change_shield: the lane change was refused and driven as IDLE
    "braked",  # with headway_shield: the action was driven as SLOWER (too near the car ahead)
    "stopped",  # with headway_shield_stop: SLOWER targeted the slower car ahead's speed, below the lowest target
    "lane",  # highway-env's lane index of the lane the agent is in
    "speed",  # [m/s]
    "target_speed",  # [m/s] the speed the low-level controller tracks (meta-actions change it)
    "front",  # what is ahead in the agent's lane: agent, traffic, object, or empty
    "front_gap",  # [m] bumper to bumper, along the agent's lane
    "front_closing",  # [m/s] how fast the gap shrinks (agent's speed minus the front's, along the lane)
    "front_ttc",  # [s] time to collision at these speeds (empty when the gap does not shrink)
    "rear",
    "rear_gap",  # [m]
    "rear_closing",  # [m/s] how fast the one behind comes nearer
    # The lanes beside it, where LANE_LEFT / LANE_RIGHT would take it: whether there is one (at the road's edge
    # highway-env keeps the lane), then the bumper-to-bumper gaps along it to the nearest vehicle ahead of it and
    # behind it there (0: alongside; empty when there is no lane or nobody in it).
    "has_left",
    "has_right",
    "left_front_gap",  # [m]
    "left_front_closing",  # [m/s] how fast that gap shrinks
    "left_rear_gap",  # [m]
    "left_rear_closing",  # [m/s]
    "right_front_gap",
    "right_front_closing",
    "right_rear_gap",
    "right_rear_closing",
    "reward",  # the step's env reward
    "crashed",  # after the step
    "crash_with",  # on the step it crashed
    "crash_side",
)


def vehicle_situation(core: Any, vehicle: Any) -> dict[str, Any]:
    """What :data:`TRACE_COLUMNS` records of one vehicle's surroundings: lane, speeds, front and rear neighbours
    (:func:`ind_sb3.envs.road.lane_neighbours`: gaps and closing speeds along its lane), and the gaps and
    closing speeds in the lanes beside it (:func:`ind_sb3.envs.road.side_lane_index`)."""
    lane_index = vehicle.lane_index
    front, rear = lane_neighbours(core, vehicle)
    row: dict[str, Any] = {
        "lane": int(lane_index[2]) if lane_index else -1,
        "speed": float(vehicle.speed),
        "target_speed": float(getattr(vehicle, "target_speed", math.nan)),
        "front": "" if front is None else road_object_kind(core, front[0]),
        "front_gap": math.nan if front is None else front[1],
        "front_closing": math.nan if front is None else front[2],
        "front_ttc": math.nan if front is None or front[2] <= 0 else front[1] / front[2],
        "rear": "" if rear is None else road_object_kind(core, rear[0]),
        "rear_gap": math.nan if rear is None else rear[1],
        "rear_closing": math.nan if rear is None else rear[2],
    }
    for side in ("left", "right"):
        lane = side_lane_index(core, vehicle, side)
        row[f"has_{side}"] = lane is not None
        neighbours = lane_neighbours(core, vehicle, lane) if lane else (None, None)
        for where, neighbour in zip(("front", "rear"), neighbours, strict=True):
            row[f"{side}_{where}_gap"] = math.nan if neighbour is None else neighbour[1]
            row[f"{side}_{where}_closing"] = math.nan if neighbour is None else neighbour[2]
    return row


#: A time to collision with what is ahead below this [s] is a close call.
CLOSE_TTC = 2.0

#: The kinds of crash :func:`crash_kinds` tells apart, by the decision the agent crashed on (its state before it).
CRASH_KINDS = {
    "cut-in": (
        f"a lane change into a gap lane_change_shield refuses (a vehicle within {SAFE_LANE_CHANGE_GAP:g} m ahead or "
        f"behind in the new lane, or closing in to meet it within {SAFE_LANE_CHANGE_TTC:g} s)"
    ),
    "late swerve": f"another lane change, away from a car ahead under {CLOSE_TTC:g} s",
    "lane change": "any other lane change",
    "too close": f"no lane change (or one the road's edge or a shield refused), a car ahead under {CLOSE_TTC:g} s",
    "other": "the rest (e.g. hit from behind, or from the side while keeping the lane)",
}


def crash_kinds(trace: pd.DataFrame) -> pd.DataFrame:
    """The crashes of a :data:`TRACE_COLUMNS` trace, one row each (spawn crashes, on an agent's first step, left
    out: no policy chose them), with their :data:`CRASH_KINDS` ``kind``.

    :return: the crashed decisions' trace rows plus ``kind``
    """
    crashes = trace[trace["crashed"] & (trace["step"] > 1)].copy()
    # A lane change a shield refused was driven as IDLE (lane_change_shield) or SLOWER (headway_shield).
    made = ~(crashes["shielded"].astype(bool) | crashes.get("braked", pd.Series(False, crashes.index)).astype(bool))
    left = crashes["action"].eq("LANE_LEFT") & crashes["has_left"].astype(bool) & made
    right = crashes["action"].eq("LANE_RIGHT") & crashes["has_right"].astype(bool) & made
    changes = left | right
    near = pd.Series(False, index=crashes.index)
    for side, moved in (("left", left), ("right", right)):
        for where in ("front", "rear"):
            near |= moved & gap_is_unsafe(crashes[f"{side}_{where}_gap"], crashes[f"{side}_{where}_closing"])
    close = crashes["front_ttc"] < CLOSE_TTC
    crashes["kind"] = np.select(
        [near, changes & close, changes, close], ["cut-in", "late swerve", "lane change", "too close"], "other"
    )
    return crashes


def crash_kind_table(crashes: pd.DataFrame, agents: list[str]) -> pd.DataFrame:
    """Crashes per :data:`CRASH_KINDS` kind (rows) and agent (columns, plus ``all``), from :func:`crash_kinds`."""
    table = pd.DataFrame(0, index=list(CRASH_KINDS), columns=agents)
    for (kind, agent), n in crashes.groupby(["kind", "agent"]).size().items():
        table.loc[kind, agent] = int(n)
    table["all"] = table.sum(axis=1)
    return table


def action_name(env: HighwayMultiAgentEnv, agent: str, action: Any) -> str:
    """A readable action: the meta-action's name for discrete actions, the rounded values for continuous ones."""
    action_type = env.core.action_type
    types = getattr(action_type, "agents_action_types", None)
    own = types[env.possible_agents.index(agent)] if types else action_type
    names = getattr(own, "actions", None)
    if isinstance(names, Mapping):
        return str(names[int(action)])
    return " ".join(f"{v:+.3f}" for v in np.asarray(action, dtype=float).reshape(-1))


class StepTrace:
    """A :class:`~ind_sb3.evaluation.loop.StepObserver` that keeps one :data:`TRACE_COLUMNS` row per agent step.

    :param driver: the name to record as every action when the policy's actions are ignored (a rule-based driver
        such as ``idm`` drives the vehicles itself); None records the actions
    """

    def __init__(self, driver: str | None = None) -> None:
        self.driver = driver
        self.rows: list[dict[str, Any]] = []
        self._pending: dict[str, dict[str, Any]] = {}
        self._episode = 0
        self._seed = 0
        self._step = 0

    def episode_start(self, env: HighwayMultiAgentEnv, episode: int, seed: int) -> None:
        self._episode, self._seed, self._step = episode, seed, 0
        self._pending = {}

    def before_step(self, env: HighwayMultiAgentEnv, actions: Mapping[str, Any]) -> None:
        core = env.core
        self._step += 1
        time_s = (self._step - 1) / core.config["policy_frequency"]
        for agent, action in actions.items():
            vehicle = core.controlled_vehicles[env.possible_agents.index(agent)]
            self._pending[agent] = {
                "episode": self._episode,
                "seed": self._seed,
                "step": self._step,
                "time_s": time_s,
                "agent": agent,
                "action": self.driver or action_name(env, agent, action),
                **vehicle_situation(core, vehicle),
            }

    def after_step(
        self,
        env: HighwayMultiAgentEnv,
        rewards: Mapping[str, float],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> None:
        for agent, reward in rewards.items():
            info = infos[agent]
            row = self._pending.pop(agent)
            row.update(
                shielded=bool(info.get("shielded", False)),
                braked=bool(info.get("braked", False)),
                stopped=bool(info.get("stopped", False)),
                reward=float(reward),
                crashed=bool(info["crashed"]),
                crash_with=str(info.get("crash_with", "")),
                crash_side=str(info.get("crash_side", "")),
            )
            self.rows.append(row)

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=list(TRACE_COLUMNS))


@dataclasses.dataclass
class Replay:
    """One replayed evaluation episode."""

    eval_seed: int
    episode: int
    """The episode's index in the evaluation (``eval.csv``'s ``episode``)."""
    records: list[EpisodeRecord]
    """Its agents' records, as ``evaluate`` writes them."""
    trace: pd.DataFrame
    """Its :data:`TRACE_COLUMNS` rows, in step order."""

    @property
    def env_seed(self) -> int:
        return evaluation_seeds(self.eval_seed, self.episode + 1)[-1]

    def crashed_agents(self) -> list[str]:
        """The agents that crashed after the first step (a spawn crash is no policy's choice)."""
        return [r.agent for r in self.records if r.crashed and not r.spawn_crash]


def _is_chosen_crash(records: list[EpisodeRecord], agent: str | None) -> bool:
    return any(r.crashed and not r.spawn_crash and (agent is None or r.agent == agent) for r in records)


def replay_evaluation(
    make_policy: Callable[[], Policy],
    env: HighwayMultiAgentEnv,
    eval_seed: int,
    *,
    episode: int | None = None,
    crash: int = 1,
    agent: str | None = None,
    within: int = DEFAULT_EVAL_EPISODES,
    algos: Mapping[str, str] | None = None,
    driver: str | None = None,
) -> Replay:
    """Replay episode ``episode`` of evaluation seed ``eval_seed``, or the ``crash``-th episode with a crash.

    :param make_policy: a new policy in its initial state
    :param env: the env (``render_mode="rgb_array"`` for a video)
    :param episode: the episode index to replay; None: search the first ``within`` episodes for the ``crash``-th
        one in which an agent (``agent``, if given) crashed after its first step
    :param driver: :class:`StepTrace`'s ``driver``
    :raises ConfigError: a negative or too large episode, a crash number below 1, or fewer such crashes than asked
    """
    if agent is not None and agent not in env.possible_agents:
        raise ConfigError(f"unknown agent {agent!r}; this env's agents: " + ", ".join(env.possible_agents))
    if episode is not None and not 0 <= episode < EVAL_SEED_STRIDE:
        raise ConfigError(f"the episode must be between 0 and {EVAL_SEED_STRIDE - 1}, got {episode}")
    if episode is None and crash < 1:
        raise ConfigError(f"the crash number must be an integer >= 1 (1: the first), got {crash}")
    if episode is None and within < 1:
        raise ConfigError(f"the episodes to search must be an integer >= 1, got {within}")
    seeds = evaluation_seeds(eval_seed, within if episode is None else episode + 1)
    policy = make_policy()
    found = 0
    for e, seed in enumerate(seeds):
        trace = StepTrace(driver) if episode is None or e == episode else None
        result = evaluate_policy(policy, env, [seed], algos, first_episode=e, observer=trace)
        if trace is None:
            continue
        if episode is None:
            found += _is_chosen_crash(result.records, agent)
            if found < crash:
                continue
        replay = Replay(eval_seed, e, result.records, trace.frame())
        break
    else:
        who = f"{agent} " if agent else "an agent "
        raise ConfigError(
            f"{found} of the first {within} episodes of evaluation seed {eval_seed} have {who}crashing after its "
            f"first step, fewer than the {crash} asked; search more episodes (--within) or give --episode"
        )
    return replay


def film_replay(
    make_policy: Callable[[], Policy],
    env: HighwayMultiAgentEnv,
    replay: Replay,
    path: str | Path,
    algos: Mapping[str, str] | None = None,
    driver: str | None = None,
) -> None:
    """Write ``replay``'s episode as an MP4, every controlled vehicle in its own panel.

    The episodes up to it are replayed again from a new policy (``env`` built with ``render_mode="rgb_array"``),
    and the filmed episode's trace must equal ``replay``'s.

    :raises RuntimeError: when it does not (the policy or the env is not deterministic given the seed)
    """
    policy = make_policy()
    seeds = evaluation_seeds(replay.eval_seed, replay.episode + 1)
    if replay.episode:
        evaluate_policy(policy, env, seeds[:-1], algos)
    trace = StepTrace(driver)
    evaluate_policy(policy, env, seeds[-1:], algos, video_path=Path(path), first_episode=replay.episode, observer=trace)
    if not trace.frame().equals(replay.trace):
        raise RuntimeError(
            f"the filmed replay of episode {replay.episode} differs from the first replay: the policy or the env "
            "is not deterministic given the seed"
        )
