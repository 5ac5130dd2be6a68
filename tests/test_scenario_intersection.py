"""intersection-v0: per-agent reward and termination, stock equality with one agent, traffic, IDM isolation."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import gymnasium
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.envs.scenarios.intersection import IntersectionIDMVehicle
from ind_sb3.evaluation.policies import IDMPolicy
from ind_sb3.experiment import load_experiment

from .conftest import check_scenario_env, compare_with_stock, stock_single_agent_config
from .helpers import PROJECT_ROOT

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


def reference_reward(env, index: int) -> float:
    """highway-env's per-vehicle intersection reward written out by hand for controlled vehicle ``index``."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    low, high = cfg["reward_speed_range"]
    scaled_speed = min(max((vehicle.speed - low) / (high - low), 0.0), 1.0)
    if has_arrived(vehicle):
        reward = cfg["arrived_reward"]
    else:
        reward = cfg["collision_reward"] * float(vehicle.crashed) + cfg["high_speed_reward"] * scaled_speed
    return reward * float(vehicle.on_road)


def test_pettingzoo_api_seed_and_fast_paths():
    check_scenario_env("intersection-v0", LIGHT, num_cycles=20, seeds=[0, 1])


def test_make_env_with_three_agents():
    env = make_env("intersection-v0", config={"controlled_vehicles": 3})
    obs, _ = env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1", "agent_2"]
    assert obs["agent_0"].shape == (15, 7)  # the intersection's own Kinematics defaults
    assert env.action_space("agent_0").n == 3  # SLOWER, IDLE, FASTER


@pytest.mark.parametrize("fast", [True, False])
def test_one_agent_equals_stock_intersection_env(fast):
    env = make_env("intersection-v0", config={**LIGHT, "controlled_vehicles": 1}, fast_observation=fast)
    stock = gymnasium.make("intersection-v0", config=stock_single_agent_config(env.env_config))
    rng = np.random.default_rng(5)
    # Mostly FASTER, so that some episodes arrive; the observations include the traffic spawned and cleared.
    infos = compare_with_stock(env, stock, [0, 1, 2], lambda: int(rng.choice(3, p=[0.1, 0.2, 0.7])))
    ends = {"arrived" if info["arrived"] else "crashed" if info["crashed"] else "timeout" for info in infos}
    assert {"arrived", "crashed"} <= ends


def test_one_agent_equals_stock_with_highway_envs_own_idm_class(restore_idm):
    """Our traffic class changes nothing: stock with IDMVehicle itself (which it reconfigures) drives the same."""
    env = make_env("intersection-v0", config={**LIGHT, "controlled_vehicles": 1})
    config = stock_single_agent_config(env.env_config)
    config["other_vehicles_type"] = "highway_env.vehicle.behavior.IDMVehicle"
    stock = gymnasium.make("intersection-v0", config=config)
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
    env = make_env("intersection-v0", config=LIGHT)
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 1))
    assert {name: getattr(IDMVehicle, name) for name in IDM_SETTINGS} == settings
    assert all(
        type(v) is IntersectionIDMVehicle for v in env.core.road.vehicles if v not in env.core.controlled_vehicles
    )
    assert IntersectionIDMVehicle.DISTANCE_WANTED == 7
    assert np.array_equal(_highway_trajectory(), before)
    # What the isolation prevents: the stock env reconfigures IDMVehicle, and highway traffic drives differently.
    gymnasium.make("intersection-v0").reset(seed=0)
    assert IDMVehicle.DISTANCE_WANTED == 7
    after = _highway_trajectory()
    assert after.shape != before.shape or not np.array_equal(after, before)


@pytest.mark.parametrize("n_agents", [3, 4])
def test_agents_spawn_one_per_entry_apart_with_other_exits(n_agents):
    env = make_env("intersection-v0", config={**LIGHT, "controlled_vehicles": n_agents})
    exits: dict[int, set[str]] = {i: set() for i in range(n_agents)}
    for seed in range(12):
        env.reset(seed=seed)
        vehicles = env.core.controlled_vehicles
        for i, vehicle in enumerate(vehicles):
            assert vehicle.lane_index == (f"o{i}", f"ir{i}", 0)
            destination = vehicle.route[-1][1]
            assert destination != f"o{i}"  # no U-turn
            assert len(vehicle.route) == 3  # entry, turn, exit: a direct route
            exits[i].add(destination)
        assert min(np.linalg.norm(a.position - b.position) for a, b in itertools.combinations(vehicles, 2)) > 40
    assert all(exits[i] == {f"o{k}" for k in range(4)} - {f"o{i}"} for i in exits)


def test_every_agent_gets_its_own_reference_reward_and_end():
    env = make_env("intersection-v0", config=LIGHT)
    rng = np.random.default_rng(1)
    checked_after_other_done = {"crashed": 0, "arrived": 0}
    ends = {"crashed": 0, "arrived": 0}
    for seed in range(6):
        env.reset(seed=seed)
        done: dict[str, str] = {}
        while env.agents:
            actions = {a: int(rng.integers(3)) for a in env.agents}
            _, rewards, terminations, truncations, infos = env.step(actions)
            for agent, reward in rewards.items():
                index = int(agent.split("_")[1])
                vehicle = env.core.controlled_vehicles[index]
                assert reward == pytest.approx(reference_reward(env, index), abs=1e-12)
                assert terminations[agent] == (vehicle.crashed or has_arrived(vehicle))
                for how in set(done.values()):
                    checked_after_other_done[how] += 1
                if terminations[agent] or truncations[agent]:
                    how = "arrived" if has_arrived(vehicle) else "crashed" if vehicle.crashed else "timeout"
                    assert infos[agent]["success"] == (how == "arrived" and not vehicle.crashed)
                    if how != "timeout":
                        ends[how] += 1
                        done[agent] = how
                    if how == "arrived":
                        assert reward == env.core.config["arrived_reward"]  # earned once, on the last step
    assert min(ends.values()) > 0
    assert min(checked_after_other_done.values()) > 0


def test_traffic_keeps_spawning_and_leaving():
    # One agent, waiting at its entry; the traffic from the other three sides crosses and leaves the map.
    env = make_env("intersection-v0", config={**LIGHT, "controlled_vehicles": 1, "duration": 40})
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
    env = make_env("intersection-v0", config=LIGHT)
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


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"action": {"type": "ContinuousAction"}}, "action.type must be 'DiscreteMetaAction' on intersection-v0"),
        ({"controlled_vehicles": 5}, "controlled_vehicles must be at most 4 on intersection-v0"),
        ({"destination": "o7"}, "destination must be null (a random exit per agent) or one of o0, o1, o2, o3"),
        ({"spawn_probability": 2}, "spawn_probability must be a number in [0, 1]"),
    ],
)
def test_bad_config_is_one_line(config, message):
    with pytest.raises(ConfigError) as info:
        load_experiment(base={"env_id": "intersection-v0", "env": config, "episodes": 1})
    assert message in str(info.value) and "\n" not in str(info.value)


def test_experiment_yaml_is_the_scenario_default():
    exp = load_experiment(PROJECT_ROOT / "experiments/intersection.yaml")
    assert exp.env_id == "intersection-v0" and exp.env == validate_env_config("intersection-v0", {})
