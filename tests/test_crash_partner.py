"""What an agent crashed into and where it was (``crash_with``, ``crash_side``), on scripted collisions.

Each test places the vehicles of a fresh reset by hand (an empty road but for them), drives until the crash and
checks both parties' info, their episode records and the evaluation's crash breakdown.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from highway_env.vehicle.objects import Obstacle

from ind_sb3.envs.multi_agent import crash_partner, make_env
from ind_sb3.evaluation.loop import crash_breakdown, crash_markdown
from ind_sb3.results.metrics import EpisodeTracker

from .helpers import FASTER, IDLE, LANE_RIGHT, SLOWER, place


def drive(env: Any, actions: dict[str, int], steps: int = 8) -> tuple[EpisodeTracker, dict[str, dict]]:
    """Step with fixed actions until every agent is done or ``steps`` pass; the tracker and each agent's last info."""
    tracker = EpisodeTracker(env.possible_agents, dict.fromkeys(env.possible_agents, "scripted"))
    tracker.reset()
    last: dict[str, dict] = {}
    for _ in range(steps):
        if not env.agents:
            break
        _, rewards, terminations, truncations, infos = env.step({a: actions[a] for a in env.agents})
        tracker.step(rewards, terminations, truncations, infos)
        last.update(infos)
    return tracker, last


def two_agents() -> Any:
    env = make_env("highway-v0", {"controlled_vehicles": 2, "vehicles_count": 0, "lanes_count": 2})
    env.reset(seed=0)
    return env


def test_rear_end_between_agents_names_both_sides() -> None:
    env = two_agents()
    rear, front = env.core.controlled_vehicles
    place(rear, 0, 100.0, 30.0)
    place(front, 0, 135.0, 5.0)  # reached in the second step: not a spawn crash
    tracker, last = drive(env, {"agent_0": FASTER, "agent_1": SLOWER})
    assert last["agent_0"]["crashed"] and last["agent_1"]["crashed"]
    assert (last["agent_0"]["crash_with"], last["agent_0"]["crash_side"]) == ("agent", "ahead")
    assert (last["agent_1"]["crash_with"], last["agent_1"]["crash_side"]) == ("agent", "behind")
    records = {r.agent: r for r in tracker.records}
    assert (records["agent_0"].crash_with, records["agent_0"].crash_side) == ("agent", "ahead")
    assert (records["agent_1"].crash_with, records["agent_1"].crash_side) == ("agent", "behind")
    assert not records["agent_0"].spawn_crash
    frame = pd.DataFrame([vars(r) for r in tracker.records])
    assert crash_breakdown(frame) == {
        "agent ahead": {"agent_0": 1, "agent_1": 0},
        "agent behind": {"agent_0": 0, "agent_1": 1},
    }
    assert "| agent ahead | 1 | 0 | 1 |" in crash_markdown(crash_breakdown(frame))


def test_lane_change_into_an_agent_is_beside() -> None:
    env = two_agents()
    changer, neighbour = env.core.controlled_vehicles
    place(changer, 0, 100.0, 25.0)
    place(neighbour, 1, 101.0, 25.0)
    _, last = drive(env, {"agent_0": LANE_RIGHT, "agent_1": IDLE})
    assert last["agent_0"]["crashed"]
    assert (last["agent_0"]["crash_with"], last["agent_0"]["crash_side"]) == ("agent", "beside")
    assert (last["agent_1"]["crash_with"], last["agent_1"]["crash_side"]) == ("agent", "beside")


def test_traffic_and_objects_are_told_apart() -> None:
    env = make_env("highway-v0", {"controlled_vehicles": 1, "vehicles_count": 1, "lanes_count": 2})
    env.reset(seed=0)
    (agent,) = env.core.controlled_vehicles
    traffic = next(v for v in env.core.road.vehicles if v is not agent)
    place(agent, 0, 100.0, 30.0)
    place(traffic, 0, 112.0, 0.0)
    _, last = drive(env, {"agent_0": FASTER})
    assert (last["agent_0"]["crash_with"], last["agent_0"]["crash_side"]) == ("traffic", "ahead")

    _, infos = env.reset(seed=0)  # a reset forgets the last episode's crash
    assert infos["agent_0"]["crash_with"] == infos["agent_0"]["crash_side"] == ""
    (agent,) = env.core.controlled_vehicles
    traffic = next(v for v in env.core.road.vehicles if v is not agent)
    place(agent, 0, 100.0, 30.0)
    place(traffic, 1, 400.0, 20.0)  # far away, in the other lane
    env.core.road.objects.append(Obstacle(env.core.road, agent.lane.position(115.0, 0)))
    _, last = drive(env, {"agent_0": FASTER})
    assert (last["agent_0"]["crash_with"], last["agent_0"]["crash_side"]) == ("object", "ahead")


def test_no_crash_no_partner_and_old_records_are_unknown() -> None:
    env = two_agents()
    _, last = drive(env, {"agent_0": IDLE, "agent_1": IDLE}, steps=3)
    assert all(info["crash_with"] == info["crash_side"] == "" for info in last.values())
    old = pd.DataFrame(
        {"agent": ["agent_0", "agent_1"], "crashed": [True, False], "spawn_crash": [False, False]}
    )  # an eval.csv written before the fields existed
    assert crash_breakdown(old) == {"unknown": {"agent_0": 1, "agent_1": 0}}
    spawn = old.assign(spawn_crash=[True, False], crash_with=["traffic", ""], crash_side=["ahead", ""])
    assert crash_breakdown(spawn) == {"spawn": {"agent_0": 1, "agent_1": 0}}
    assert crash_breakdown(old.assign(crashed=False)) == {}


@pytest.mark.parametrize("offset, side", [((6.0, 0.5), "ahead"), ((-6.0, -0.5), "behind"), ((1.0, 2.5), "beside")])
def test_side_follows_the_larger_axis(offset: tuple[float, float], side: str) -> None:
    env = make_env("highway-v0", {"controlled_vehicles": 2, "vehicles_count": 0, "lanes_count": 3})
    env.reset(seed=0)
    ego, other = env.core.controlled_vehicles
    place(ego, 1, 100.0, 20.0)
    place(other, 1, 100.0 + offset[0], 20.0)
    other.position = other.position + np.array([0.0, offset[1]])
    other.crashed = True
    assert crash_partner(env.core, ego) == ("agent", side)
