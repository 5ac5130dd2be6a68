"""intersection-v0 for N agents: the contract (stock equality with one agent, per-agent signals, spawns, config
errors, one-agent training), routes to the other exits, traffic spawning, the isolation of its IDM class, IDM."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import gymnasium
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.scenarios.intersection import IntersectionIDMVehicle
from ind_sb3.evaluation.policies import IDMPolicy

from .helpers import compare_with_stock, stock_single_agent_config
from .scenario_checks import ScenarioContract

ENV_ID = "intersection-v0"
#: Fewer vehicles than the defaults, so that the tests run in seconds; spawning still happens every step.
LIGHT = {"initial_vehicle_count": 4, "spawn_probability": 0.5}
IDM_SETTINGS = ("DISTANCE_WANTED", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN")


@pytest.fixture
def restore_idm() -> Iterator[None]:
    """Undo what a stock intersection env does to highway-env's IDMVehicle class (for the tests after this one)."""
    saved = {name: vars(IDMVehicle)[name] for name in IDM_SETTINGS}
    yield
    for name, value in saved.items():
        setattr(IDMVehicle, name, value)


def has_arrived(vehicle) -> bool:
    """``IntersectionEnv.has_arrived`` written out: 25 m into an exit lane (inner node -> outer node)."""
    start, end, _ = vehicle.lane_index
    return "il" in start and "o" in end and vehicle.lane.local_coordinates(vehicle.position)[0] >= 25


def reference_reward(env, index: int, action: int) -> float:
    """highway-env's per-vehicle intersection reward written out by hand for controlled vehicle ``index`` (it has
    no action term)."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    low, high = cfg["reward_speed_range"]
    scaled_speed = min(max((vehicle.speed - low) / (high - low), 0.0), 1.0)
    if has_arrived(vehicle):
        reward = cfg["arrived_reward"]
    else:
        reward = cfg["collision_reward"] * float(vehicle.crashed) + cfg["high_speed_reward"] * scaled_speed
    return reward * float(vehicle.on_road)


def reference_terminated(env, index: int) -> bool:
    """The agent's own crash or arrival (``IntersectionEnv._agent_is_terminal``), not another agent's."""
    vehicle = env.core.controlled_vehicles[index]
    return bool(vehicle.crashed) or has_arrived(vehicle)


def reference_success(env, index: int, terminated: bool, truncated: bool) -> bool:
    """Arrived at its exit uncrashed (and so with ``arrived_reward``, earned on that last step)."""
    vehicle = env.core.controlled_vehicles[index]
    return terminated and has_arrived(vehicle) and not vehicle.crashed


class TestIntersectionContract(ScenarioContract):
    env_id = ENV_ID
    base_config = LIGHT
    agents = 3  # at most four fit, one per entry
    reference_reward = staticmethod(reference_reward)
    reference_terminated = staticmethod(reference_terminated)
    reference_success = staticmethod(reference_success)
    # Other agents end by crashing and by arriving (an arrived vehicle drives on, out of the episode).
    rewards_after_other_ends = (("crash", 6), ("terminal", 6))
    reward_seeds = 6
    # Crashes and arrivals with one agent too; the observations include the traffic spawned and cleared.
    stock_ends = frozenset({"crash", "terminal"})
    pettingzoo_cycles = 20
    spawn_seeds = 12  # a reset simulates 3 s of traffic first
    agent_spacing = 40.0  # one per entry, 60 m before the crossing
    traffic_clearance = 20.0  # highway-env removes the traffic within 20 m of a controlled vehicle
    bad_configs = (
        ({"action": {"type": "ContinuousAction"}}, "action.type must be 'DiscreteMetaAction' on intersection-v0"),
        ({"destination": "o7"}, "destination must be null (a random exit per agent) or one of o0, o1, o2, o3"),
        ({"spawn_probability": 2}, "spawn_probability must be a number in [0, 1]"),
    )
    experiment_yaml = "intersection.yaml"

    def most_agents(self) -> int:
        return 4

    def too_many_agents_error(self, n: int) -> str:
        return (
            f"controlled_vehicles must be at most 4 on {ENV_ID} (one agent per entry; more would spawn on top of "
            f"each other), got {n}"
        )

    def spawn_lanes(self, n: int) -> list[tuple]:
        return [(f"o{i}", f"ir{i}", 0) for i in range(n)]


def test_make_env_with_three_agents():
    env = make_env(ENV_ID, config={"controlled_vehicles": 3})
    obs, _ = env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1", "agent_2"]
    assert obs["agent_0"].shape == (15, 7)  # the intersection's own Kinematics defaults
    assert env.action_space("agent_0").n == 3  # SLOWER, IDLE, FASTER


def test_one_agent_equals_stock_with_highway_envs_own_idm_class(restore_idm):
    """Our traffic class changes nothing: stock with IDMVehicle itself (which it reconfigures) drives the same."""
    env = make_env(ENV_ID, config={**LIGHT, "controlled_vehicles": 1})
    config = stock_single_agent_config(env.env_config)
    config["other_vehicles_type"] = "highway_env.vehicle.behavior.IDMVehicle"
    stock = gymnasium.make(ENV_ID, config=config)
    actions = itertools.cycle([1, 2, 2])
    compare_with_stock(env, stock, [0, 1, 2], lambda: next(actions))
    assert IDMVehicle.DISTANCE_WANTED == 7  # the stock env did reconfigure highway-env's class


def _highway_trajectory() -> np.ndarray:
    env = make_env("highway-v0", config={"vehicles_count": 8, "vehicles_density": 1, "duration": 15})
    obs, _ = env.reset(seed=0)
    frames = []
    while env.agents:
        obs, *_ = env.step(dict.fromkeys(env.agents, 1))
        frames.append(np.stack([obs[a] for a in sorted(obs)]))
    return np.concatenate(frames)


def test_intersection_leaves_highway_traffic_alone(restore_idm):
    before = _highway_trajectory()
    settings = {name: getattr(IDMVehicle, name) for name in IDM_SETTINGS}
    env = make_env(ENV_ID, config=LIGHT)
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 1))
    assert {name: getattr(IDMVehicle, name) for name in IDM_SETTINGS} == settings
    assert all(
        type(v) is IntersectionIDMVehicle for v in env.core.road.vehicles if v not in env.core.controlled_vehicles
    )
    assert IntersectionIDMVehicle.DISTANCE_WANTED == 7
    assert np.array_equal(_highway_trajectory(), before)
    # What the isolation prevents: the stock env reconfigures IDMVehicle, and highway traffic drives differently.
    gymnasium.make(ENV_ID).reset(seed=0)
    assert IDMVehicle.DISTANCE_WANTED == 7
    after = _highway_trajectory()
    assert after.shape != before.shape or not np.array_equal(after, before)


@pytest.mark.parametrize("n_agents", [3, 4])
def test_agents_get_direct_routes_to_the_other_exits(n_agents):
    env = make_env(ENV_ID, config={**LIGHT, "controlled_vehicles": n_agents})
    exits: dict[int, set[str]] = {i: set() for i in range(n_agents)}
    for seed in range(12):
        env.reset(seed=seed)
        for i, vehicle in enumerate(env.core.controlled_vehicles):
            assert vehicle.route[0] == (f"o{i}", f"ir{i}", 0)  # from its own entry
            destination = vehicle.route[-1][1]
            assert destination != f"o{i}"  # no U-turn
            assert len(vehicle.route) == 3  # entry, turn, exit: a direct route
            exits[i].add(destination)
    assert all(exits[i] == {f"o{k}" for k in range(4)} - {f"o{i}"} for i in exits)


def test_traffic_keeps_spawning_and_leaving():
    # One agent, waiting at its entry; the traffic from the other three sides crosses and leaves the map.
    env = make_env(ENV_ID, config={**LIGHT, "controlled_vehicles": 1, "duration": 40})
    env.reset(seed=2)
    seen = {id(v) for v in env.core.road.vehicles}
    new, gone = 0, 0
    while env.agents:
        current = {id(v) for v in env.core.road.vehicles}
        env.step(dict.fromkeys(env.agents, 0))
        after = {id(v) for v in env.core.road.vehicles}
        new += len(after - seen)
        gone += len(current - after)
        seen |= after
    assert new >= 8 and gone >= 3
    assert env.core.controlled_vehicles[0] in env.core.road.vehicles


def test_idm_baseline_keeps_routes_and_drives_through():
    env = make_env(ENV_ID, config=LIGHT)
    policy = IDMPolicy()
    arrived = 0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        routes = [list(v.route) for v in env.core.controlled_vehicles]
        policy.reset(env)
        assert [v.route for v in env.core.controlled_vehicles] == routes
        assert all(type(v) is IntersectionIDMVehicle for v in env.core.controlled_vehicles)
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(env, obs))
            arrived += sum(info["arrived"] for info in infos.values())
    assert arrived >= 3
