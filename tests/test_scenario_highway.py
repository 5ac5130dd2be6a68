"""highway-v0 for N agents, the paper's scenario: the contract (stock equality with one agent, per-agent rewards,
spawns, config errors, one-agent training) and what highway-v0 alone gets wrong (every agent's reward and end
would be vehicle 0's)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ind_sb3.envs.multi_agent import make_env

from .scenario_checks import ScenarioContract

ENV_ID = "highway-v0"
#: Light, short traffic: at the paper's density 5 highway-env itself spawns cars touching each other (test_env.py's
#: spawn-crash test), and its 40 s episodes make every check slow.
LIGHT_SHORT = {"vehicles_count": 5, "vehicles_density": 2, "duration": 10}


def reference_reward(env, index: int, action: int) -> float:
    """highway-env's highway-v0 reward written out by hand for controlled vehicle ``index`` (no action term)."""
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


class TestHighwayContract(ScenarioContract):
    env_id = ENV_ID
    base_config = LIGHT_SHORT
    reference_reward = staticmethod(reference_reward)
    pettingzoo_cycles = 40
    bad_configs = (
        ({"vehicle_density": 2}, "unknown highway-v0 config key 'vehicle_density' (did you mean 'vehicles_density'"),
    )
    experiment_yaml = "paper.yaml"
    # Every algorithm family the coordinator drives (off-policy, on-policy, recurrent) on the paper's scenario, and
    # DQN with n-step returns (SB3's NStepReplayBuffer: its returns read the episode ends the coordinator stores).
    training_checks = (
        ("dqn", 100),
        ("dqn:n_steps=3", 100),
        ("ppo", 70),
        ("qrdqn", 100),
        ("a2c", 70),
        ("trpo", 70),
        ("recurrentppo", 70),
    )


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
    assert rewards[agent] == pytest.approx(reference_reward(env, index, 3))
    # The crashed vehicle stays on the road and brakes to a stop.
    assert vehicle in env.core.road.vehicles
    speeds = []
    while env.agents:
        env.step(dict.fromkeys(env.agents, 1))
        speeds.append(vehicle.speed)
    assert speeds[-1] < 1.0
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(speeds))
