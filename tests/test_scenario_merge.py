"""merge-v0 for N agents: the contract (stock equality with one agent, per-agent signals, spawns, config errors,
one-agent training), the spawn layout, success at the end of the merge, the time limit, IDM."""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.controller import ControlledVehicle

from ind_sb3.envs.multi_agent import make_env
from ind_sb3.evaluation.policies import IDMPolicy

from .scenario_checks import ScenarioContract

ENV_ID = "merge-v0"


def reference_reward(env, index: int, action: int) -> float:
    """highway-env's merge reward (``MergeEnv._reward``) written out for controlled vehicle ``index``."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    low, high = cfg["reward_speed_range"]
    scaled_speed = (vehicle.speed - low) / (high - low)  # not clipped in the merge
    merging_penalty = sum(
        (v.target_speed - v.speed) / v.target_speed
        for v in env.core.road.vehicles
        if v.lane_index == ("b", "c", 2) and isinstance(v, ControlledVehicle)
    )
    raw = (
        cfg["collision_reward"] * float(vehicle.crashed)
        + cfg["right_lane_reward"] * vehicle.lane_index[2]
        + cfg["high_speed_reward"] * scaled_speed
        + cfg["lane_change_reward"] * float(action in (0, 2))
        + cfg["merging_speed_reward"] * merging_penalty
    )
    worst = cfg["collision_reward"] + cfg["merging_speed_reward"]
    best = cfg["high_speed_reward"] + cfg["right_lane_reward"]
    return (raw - worst) / (best - worst)


def passed_the_merge(vehicle) -> bool:
    """``MergeEnv._is_terminated``'s end of the road: x past 370 m."""
    return bool(vehicle.position[0] > 370)


def reference_terminated(env, index: int) -> bool:
    """A crash, or the end of the merge (``MergeEnv._is_terminated`` for the agent's vehicle)."""
    vehicle = env.core.controlled_vehicles[index]
    return bool(vehicle.crashed) or passed_the_merge(vehicle)


def reference_success(env, index: int, terminated: bool, truncated: bool) -> bool:
    """Through the merge uncrashed; stopped by the time limit is no success."""
    vehicle = env.core.controlled_vehicles[index]
    return terminated and not vehicle.crashed and passed_the_merge(vehicle)


class TestMergeContract(ScenarioContract):
    env_id = ENV_ID
    reference_reward = staticmethod(reference_reward)
    reference_terminated = staticmethod(reference_terminated)
    reference_success = staticmethod(reference_success)
    traffic_clearance = 10.0  # the stock traffic cars closer than that to an agent are left out
    bad_configs = (({"durration": 10}, "unknown merge-v0 config key 'durration' (did you mean 'duration'"),)
    experiment_yaml = "merge.yaml"


def test_agents_start_on_the_highway_and_the_ramp():
    # The default three: right lane (the stock ego), ramp, left lane.
    env = make_env(ENV_ID)
    env.reset(seed=0)
    assert [v.lane_index for v in env.core.controlled_vehicles] == [("a", "b", 1), ("j", "k", 0), ("a", "b", 0)]
    assert len(env.core.road.vehicles) == 3 + 4  # with all of the stock traffic
    # All eight: three on the ramp, five on the highway never side by side (15 m apart at least, across lanes).
    env = make_env(ENV_ID, config={"controlled_vehicles": 8})
    env.reset(seed=0)
    highway = sorted(v.position[0] for v in env.core.controlled_vehicles if v.lane_index[:2] == ("a", "b"))
    assert len(highway) == 5 and min(np.diff(highway)) >= 15


def test_passing_the_merge_is_a_success_and_ends_the_agent():
    env = make_env(ENV_ID, config={"controlled_vehicles": 2})
    outcomes = set()
    for seed in range(6):
        env.reset(seed=seed)
        steps = 0
        while env.agents:
            # agent_0 moves to the left lane, away from the merging cars; agent_1 keeps the ramp's 20 m/s and
            # merges left once on the merging section.
            ramp = env.core.controlled_vehicles[1]
            actions = {"agent_0": 0 if steps == 0 else 1, "agent_1": 0 if ramp.lane_index == ("b", "c", 2) else 1}
            _, _, terminations, truncations, infos = env.step({a: actions[a] for a in env.agents})
            steps += 1
            for agent, info in infos.items():
                if terminations[agent] or truncations[agent]:
                    vehicle = env.core.controlled_vehicles[int(agent.split("_")[1])]
                    passed = passed_the_merge(vehicle)
                    assert terminations[agent] == (passed or vehicle.crashed)
                    assert info["success"] == (passed and not vehicle.crashed)
                    outcomes.add((agent, info["success"]))
    assert outcomes == {("agent_0", True), ("agent_0", False), ("agent_1", True), ("agent_1", False)}


def test_time_limit_truncates_stopped_agents():
    env = make_env(ENV_ID, config={"duration": 4, "controlled_vehicles": 2})
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terminations, truncations, infos = env.step(dict.fromkeys(env.agents, 4))
        steps += 1
    assert steps == 4
    assert all(truncations.values()) and not any(terminations.values())
    assert not any(info["success"] for info in infos.values())


def test_idm_baseline_drives_through_the_merge():
    env = make_env(ENV_ID)
    policy = IDMPolicy()
    successes = []
    for seed in range(4):
        env.reset(seed=seed)
        policy.reset(env)
        start = [v.position.copy() for v in env.core.controlled_vehicles]
        while env.agents:
            _, _, terminations, truncations, infos = env.step(policy.act(env, dict.fromkeys(env.agents)))
            successes += [info["success"] for a, info in infos.items() if terminations[a] or truncations[a]]
        assert all(v.position[0] > p[0] + 100 for v, p in zip(env.core.controlled_vehicles, start, strict=True))
    assert np.mean(successes) >= 0.5


def test_duration_is_a_merge_setting():
    assert make_env(ENV_ID, config={"duration": 30}).core.config["duration"] == 30
