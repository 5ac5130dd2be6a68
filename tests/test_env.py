"""The multi-agent env: per-agent reward and termination, stock equality with one agent, PettingZoo API."""

from __future__ import annotations

import itertools

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.scenarios import validate_env_config

from .conftest import stock_single_agent_config


def hand_reward(env, index: int) -> float:
    """highway-env's highway-v0 reward written out by hand for controlled vehicle ``index``."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    forward_speed = vehicle.speed * np.cos(vehicle.heading)
    low, high = cfg["reward_speed_range"]
    scaled_speed = min(max((forward_speed - low) / (high - low), 0.0), 1.0)
    lanes = env.core.road.network.all_side_lanes(vehicle.lane_index)
    right_lane = vehicle.target_lane_index[2] / max(len(lanes) - 1, 1)
    raw = (
        cfg["collision_reward"] * float(vehicle.crashed)
        + cfg["right_lane_reward"] * right_lane
        + cfg["high_speed_reward"] * scaled_speed
    )
    best = cfg["high_speed_reward"] + cfg["right_lane_reward"]
    normalized = (raw - cfg["collision_reward"]) / (best - cfg["collision_reward"])
    return normalized * float(vehicle.on_road)


@pytest.mark.parametrize("fast", [True, False])
def test_every_agent_gets_its_own_hand_computed_reward(fast):
    env = make_env(config={"vehicles_count": 6, "vehicles_density": 2}, fast_observation=fast)
    rng = np.random.default_rng(0)
    checked = set()
    for episode in range(3):
        env.reset(seed=episode)
        while env.agents:
            actions = {a: int(rng.integers(5)) for a in env.agents}
            _, rewards, terminations, _, _ = env.step(actions)
            for agent, reward in rewards.items():
                index = int(agent.split("_")[1])
                assert reward == pytest.approx(hand_reward(env, index), abs=1e-12)
                assert terminations[agent] == env.core.controlled_vehicles[index].crashed
                checked.add(agent)
    assert checked == set(env.possible_agents)


def test_rewards_differ_between_agents():
    """highway-v0 alone would hand every agent vehicle 0's reward."""
    env = make_env(config={"vehicles_count": 6})
    env.reset(seed=1)
    _, rewards, _, _, _ = env.step({a: i % 5 for i, a in enumerate(env.agents)})
    assert len(set(rewards.values())) > 1


def _find_non_first_crash(max_seed: int = 60):
    """A seed where some agent other than agent_0 crashes while agent_0 still drives."""
    for seed in range(max_seed):
        env = make_env(config={"vehicles_density": 5}, fast_observation=True)
        env.reset(seed=seed)
        for _ in range(10):
            if not env.agents:
                break
            result = env.step(dict.fromkeys(env.agents, 3))  # FASTER: crashes come soon
            terminations = result[2]
            crashed = [a for a, t in terminations.items() if t and a != "agent_0"]
            if crashed and "agent_0" in env.agents:
                return env, crashed[0], result
    raise AssertionError("no seed with a non-first-agent crash")


def test_non_first_agent_crash_terminates_only_that_agent():
    env, agent, (_obs, rewards, terminations, truncations, infos) = _find_non_first_crash()
    index = int(agent.split("_")[1])
    vehicle = env.core.controlled_vehicles[index]
    assert terminations[agent] and not truncations[agent]
    assert infos[agent]["crashed"] and vehicle.crashed
    assert agent not in env.agents and "agent_0" in env.agents
    assert rewards[agent] == pytest.approx(hand_reward(env, index))
    # The crashed vehicle stays on the road and brakes to a stop.
    assert vehicle in env.core.road.vehicles
    speeds = []
    while env.agents:
        env.step(dict.fromkeys(env.agents, 1))
        speeds.append(vehicle.speed)
    assert speeds[-1] < 1.0
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(speeds))


@pytest.mark.parametrize("fast", [True, False])
def test_one_agent_equals_stock_highway_env(fast, small_env_config):
    config = {**small_env_config, "controlled_vehicles": 1, "vehicles_density": 2}
    env = make_env(config=config, fast_observation=fast)
    stock = gymnasium.make("highway-v0", config=stock_single_agent_config(env.env_config))
    rng = np.random.default_rng(7)
    steps = 0
    for seed in (3, 4, 5):
        obs, _ = env.reset(seed=seed)
        stock_obs, _ = stock.reset(seed=seed)
        assert np.array_equal(obs["agent_0"], stock_obs)
        done = False
        while not done:
            action = int(rng.integers(5))
            obs, rewards, terminations, truncations, _ = env.step({"agent_0": action})
            stock_obs, reward, terminated, truncated, _ = stock.step(action)
            steps += 1
            assert np.array_equal(obs["agent_0"], stock_obs)
            assert rewards["agent_0"] == reward
            assert terminations["agent_0"] == terminated
            assert truncations["agent_0"] == (truncated and not terminated)
            done = terminated or truncated
            assert (env.agents == []) == done
    assert steps > 10


def test_infos_and_episode_end():
    env = make_env(config={"vehicles_count": 4, "vehicles_density": 1, "duration": 5})
    _, infos = env.reset(seed=0)
    for info in infos.values():
        assert {"speed", "crashed", "spawn_crash", "distance", "lane", "right_lane", "on_road"} <= set(info)
    last = None
    while env.agents:
        last = env.step(dict.fromkeys(env.agents, 1))
    _, _, terminations, truncations, infos = last
    for agent, info in infos.items():
        assert info["distance"] > 20  # about 25 m/s for up to 5 s
        assert terminations[agent] or truncations[agent]
    assert env.core.time >= 5


def test_spawn_crashes_are_flagged():
    flagged = 0
    env = make_env(config={"vehicles_density": 5})
    for seed in range(15):
        env.reset(seed=seed)
        _, _, terminations, _, infos = env.step(dict.fromkeys(env.agents, 4))
        for agent, info in infos.items():
            assert info["spawn_crash"] == (terminations[agent] and info["crashed"])
            flagged += info["spawn_crash"]
        if env.agents:
            _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 4))
            assert not any(info["spawn_crash"] for info in infos.values())
    assert flagged > 0


def test_pettingzoo_api():
    parallel_api_test(make_env(config={"vehicles_count": 5, "duration": 8}), num_cycles=30)


def test_pettingzoo_seed():
    parallel_seed_test(lambda: make_env(config={"vehicles_count": 5, "duration": 8}), num_cycles=20)


def test_nested_config_is_merged_not_replaced():
    env = make_env(config={"observation": {"vehicles_count": 7}})
    assert env.observation_space("agent_0").shape == (7, 6)  # the paper's six features are kept
    assert env.core.config["observation"]["observation_config"]["features"][-1] == "cos_h"
    assert len(env.possible_agents) == 3 and env.core.config["vehicles_density"] == 5


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (
            {"vehicle_density": 2},
            "unknown highway-v0 config key 'vehicle_density' (did you mean 'vehicles_density'",
        ),
        (
            {"observation": {"vehicle_count": 3}},
            "unknown observation key 'vehicle_count' (did you mean 'vehicles_count'",
        ),
        ({"observation": {"features": ["presence", "cosh"]}}, "unknown observation feature 'cosh'"),
        ({"controlled_vehicles": 0}, "controlled_vehicles (agents) must be an integer >= 1"),
        ({"observation": {"type": "OccupancyGrid"}}, "observation.type must be 'Kinematics'"),
    ],
)
def test_bad_env_config_is_rejected(config, message):
    with pytest.raises(ConfigError) as info:
        validate_env_config("highway-v0", config)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_env_id():
    with pytest.raises(ConfigError, match=r"unknown env id 'highway-v1'.*accepted: highway-v0, highway-fast-v0"):
        make_env("highway-v1")
