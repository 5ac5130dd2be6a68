"""roundabout-v0 for N agents: the contract (stock equality with one agent, per-agent signals, spawns, config
errors, one-agent training), entries and routes, success on the exit road, IDM."""

from __future__ import annotations

import numpy as np
import pytest

from ind_sb3.envs.multi_agent import make_env
from ind_sb3.evaluation.policies import IDMPolicy

from .scenario_checks import ScenarioContract

ENV_ID = "roundabout-v0"
#: Each entry's exit across the ring, by the access road an agent starts on.
OPPOSITE_EXIT = {"ser": "nxs", "wer": "exs", "eer": "wxs", "ner": "sxs"}
#: The access road of agents 0-3, and again of agents 4-7: south, west, east, north (the contract checks the lanes).
AGENT_ENTRIES = ("ser", "wer", "eer", "ner")


def reference_reward(env, index: int, action: int) -> float:
    """highway-env's roundabout reward (``RoundaboutEnv._reward``) written out for controlled vehicle ``index``."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    speeds = list(vehicle.target_speeds)
    speed_term = speeds.index(vehicle.target_speed) / 2  # index of its meta-action speed among 3
    raw = (
        cfg["collision_reward"] * float(vehicle.crashed)
        + cfg["high_speed_reward"] * speed_term
        + cfg["lane_change_reward"] * float(action in (0, 2))
    )
    normalized = (raw - cfg["collision_reward"]) / (cfg["high_speed_reward"] - cfg["collision_reward"])
    return normalized * float(vehicle.on_road)


def reference_success(env, index: int, terminated: bool, truncated: bool) -> bool:
    """Uncrashed at the time limit, on the exit road across the ring from its entry."""
    vehicle = env.core.controlled_vehicles[index]
    exit_node = OPPOSITE_EXIT[AGENT_ENTRIES[index % len(AGENT_ENTRIES)]]
    return truncated and not vehicle.crashed and exit_node in vehicle.lane_index[:2]


class TestRoundaboutContract(ScenarioContract):
    env_id = ENV_ID
    reference_reward = staticmethod(reference_reward)
    reference_success = staticmethod(reference_success)
    agent_spacing = 20.0  # the second row of entries is 20 m behind the first
    traffic_clearance = 10.0  # the stock traffic cars closer than that to an agent are left out
    experiment_yaml = "roundabout.yaml"
    # Episodes end at the time limit here: DQN's replay buffer and PPO's bootstrap both treat truncations.
    training_checks = (("dqn", 100), ("ppo", 70))
    bad_configs = (
        ({"incoming_vehicle_destinatio": 1}, "(did you mean 'incoming_vehicle_destination'"),
        ({"action": {"type": "ContinuousAction"}}, "action.type must be 'DiscreteMetaAction' on roundabout-v0"),
    )


def test_agents_start_at_every_entry_with_routes_across():
    env = make_env(ENV_ID, config={"controlled_vehicles": 8})
    env.reset(seed=0)
    entries = [v.lane_index[0] for v in env.core.controlled_vehicles]
    assert sorted(entries) == sorted(2 * list(OPPOSITE_EXIT))
    for vehicle in env.core.controlled_vehicles:
        assert vehicle.route[-1][1] == OPPOSITE_EXIT[vehicle.lane_index[0]]
    assert len(env.core.road.vehicles) == 8 + 4  # with all of the stock traffic


def test_leaving_by_the_exit_is_a_success():
    env = make_env(ENV_ID)
    outcomes = []
    for seed in range(4):
        env.reset(seed=seed)
        entries = {a: v.lane_index[0] for a, v in zip(env.agents, env.core.controlled_vehicles, strict=True)}
        actions = {"agent_0": 1, "agent_1": 4, "agent_2": 1}  # keep 8 m/s, stop at the entry, keep 8 m/s
        while env.agents:
            _, _, terminations, truncations, infos = env.step({a: actions[a] for a in env.agents})
            for agent, info in infos.items():
                if terminations[agent] or truncations[agent]:
                    vehicle = env.core.controlled_vehicles[int(agent.split("_")[1])]
                    on_exit = OPPOSITE_EXIT[entries[agent]] in vehicle.lane_index[:2]
                    assert info["exited"] == on_exit
                    assert terminations[agent] == vehicle.crashed
                    assert info["success"] == (truncations[agent] and on_exit and not vehicle.crashed)
                    outcomes.append((agent, info["success"], vehicle.crashed))
    assert ("agent_1", False, False) in outcomes  # stopped at its entry: survived, but did not get through
    assert {("agent_0", True, False), ("agent_2", True, False), ("agent_0", False, True)} <= set(outcomes)


def test_idm_baseline_keeps_its_route_and_gets_through():
    env = make_env(ENV_ID)
    policy = IDMPolicy()
    successes, speed_rewards = [], []
    for seed in range(4):
        env.reset(seed=seed)
        routes = [list(v.route) for v in env.core.controlled_vehicles]
        policy.reset(env)
        assert [list(v.route) for v in env.core.controlled_vehicles] == routes
        while env.agents:
            _, rewards, terminations, truncations, infos = env.step(policy.act(env, dict.fromkeys(env.agents)))
            speed_rewards += [r for a, r in rewards.items() if not infos[a]["crashed"]]
            successes += [info["success"] for a, info in infos.items() if terminations[a] or truncations[a]]
    assert np.mean(successes) >= 0.5
    # Driving at 16 m/s earns the full speed term, as it does for an agent at that meta-action speed (a stock
    # IDMVehicle's speed index is read among 20, 25, 30 m/s: 0 at 16 m/s, at most 10/12 here).
    assert max(speed_rewards) == pytest.approx(1.0)
