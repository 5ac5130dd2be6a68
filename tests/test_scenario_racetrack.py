"""racetrack-v0 for N agents: the contract (each agent's reward with its own continuous action, stock equality with
one agent, spawns, config errors, the coordinator's fidelity to SB3's learn() on the stock continuous racetrack),
spawning all around the circuit, off-road agents leaving the track, distances, the baselines that apply."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from ind_sb3.benchmark.cli import build_parser, plan
from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.evaluate import main as evaluate_main
from ind_sb3.evaluation.policies import IDMPolicy
from ind_sb3.evaluation.runs import evaluate_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.algorithms import ALGORITHMS, independent_methods, shared_methods

from .helpers import stock_single_agent_config
from .scenario_checks import ScenarioContract, vehicle_state

ENV_ID = "racetrack-v0"
#: DiscreteAction's five steering values (the default actions_per_axis), on ContinuousAction's [-1, 1] scale.
STEERING = (-1.0, -0.5, 0.0, 0.5, 1.0)
SHORT = {"duration": 20}
#: Traffic besides the agents for the spawn checks: up to three IDM cars where highway-env's default is one.
MORE_TRAFFIC = {"other_vehicles": 3}


def reference_reward(env, index: int, action: int) -> float:
    """highway-env's racetrack reward written out by hand for controlled vehicle ``index`` and its own action."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    _, lateral = vehicle.lane.local_coordinates(vehicle.position)
    raw = (
        cfg["lane_centering_reward"] / (1 + cfg["lane_centering_cost"] * lateral**2)
        + cfg["action_reward"] * abs(STEERING[action])
        + cfg["collision_reward"] * float(vehicle.crashed)
    )
    return (raw - cfg["collision_reward"]) / (1 - cfg["collision_reward"]) * float(vehicle.on_road)


def stock_continuous_config(env_config: dict) -> dict:
    """The stock single-agent racetrack with highway-env's own ContinuousAction (steering only)."""
    config = stock_single_agent_config(env_config)
    config["action"] = {"type": "ContinuousAction", "longitudinal": False, "lateral": True}
    return config


def reference_terminated(env, index: int) -> bool:
    """A crash, or leaving the road (``terminate_off_road``, on by default)."""
    vehicle = env.core.controlled_vehicles[index]
    return bool(vehicle.crashed) or not vehicle.on_road


def reference_success(env, index: int, terminated: bool, truncated: bool) -> bool:
    """Still on the track, uncrashed, at the time limit."""
    vehicle = env.core.controlled_vehicles[index]
    return truncated and not vehicle.crashed and bool(vehicle.on_road)


def put_agent_1_right_in_front_of_agent_0(env) -> None:
    """Agent 1 2 m ahead of agent 0 on its lane, same heading: both crash in the next step."""
    first, second = env.core.controlled_vehicles[:2]
    second.position = first.lane.position(first.lane.local_coordinates(first.position)[0] + 2.0, 0.0)
    second.heading = first.heading


class SteeringIndex(gymnasium.ActionWrapper):
    """The stock continuous racetrack driven by DiscreteAction's indices (for SB3's DQN)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.action_space = gymnasium.spaces.Discrete(len(STEERING))

    def action(self, action: int) -> np.ndarray:
        return np.array([STEERING[int(action)]], dtype=np.float32)


class TestRacetrackContract(ScenarioContract):
    env_id = ENV_ID
    base_config = SHORT
    agents = 3
    action_weights = (0.1, 0.2, 0.2, 0.3, 0.2)  # the circuit turns left
    reference_reward = staticmethod(reference_reward)
    reference_terminated = staticmethod(reference_terminated)
    reference_success = staticmethod(reference_success)
    reward_tolerance = 1e-6  # highway-env computes the action term in the action's float32 (as the stock env does)
    # Agents leave the road far more often than they meet: the first episode starts with a crash (see arrange).
    rewards_after_other_ends = (("crash", 6), ("terminal", 20))
    reward_seeds = 6
    stock_seeds = tuple(range(8))  # random steering leaves the road within seconds
    stock_steps = 26  # more than 50 m at 2 m a step
    pettingzoo_cycles = 40
    spawn_config = MORE_TRAFFIC
    spawn_seeds = 60
    agent_spacing = 20.0  # highway-env's own distance against early collisions, which ind_sb3 keeps when redrawing
    bad_configs = (
        ({"action": {"type": "OccupancyGrid"}}, "action.type must be 'DiscreteAction' or 'ContinuousAction' on"),
        ({"action": {"type": "ContinuousAction"}}, "dqn takes discrete actions, but racetrack-v0's action.type"),
        ({"action": {"type": "DiscreteMetaAction"}}, "DiscreteAction is highway-env's quantised ContinuousAction"),
        ({"action": {"actions_per_axis": 4}}, "action.actions_per_axis must be an odd integer >= 3"),
    )
    experiment_yaml = "racetrack.yaml"
    training_checks = (("dqn", 80),)

    def make_stock_env(self, env_config):
        """The stock continuous racetrack, driven by DiscreteAction's indices."""
        return SteeringIndex(gymnasium.make(ENV_ID, config=stock_continuous_config(env_config)))

    def stock_scene(self, core) -> list[tuple]:
        """Without the ego once it left the road: ind_sb3 takes an agent that left the road off the track."""
        return [vehicle_state(v) for v in core.road.vehicles if v.on_road or v is not core.vehicle]

    def arrange(self, env, seed: int) -> None:
        if seed == 0:  # agents 0 and 1 crash, agent 2 drives on
            put_agent_1_right_in_front_of_agent_0(env)


def test_make_env_with_three_agents():
    env = make_env(ENV_ID, config={"controlled_vehicles": 3})
    obs, _ = env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1", "agent_2"]
    assert obs["agent_0"].shape == (5, 9)
    assert env.action_space("agent_0").n == 5
    assert env.scenario.idle_action() == 2  # straight ahead


def test_off_road_agents_leave_the_track_crashed_ones_stay():
    env = make_env(ENV_ID, config=SHORT)
    env.reset(seed=0)
    put_agent_1_right_in_front_of_agent_0(env)
    first, second = env.core.controlled_vehicles[:2]
    _, _, terminations, _, infos = env.step({"agent_0": 2, "agent_1": 2, "agent_2": 0})  # agent 2 steers hard right
    assert terminations["agent_0"] and terminations["agent_1"] and infos["agent_0"]["crashed"]
    while "agent_2" in env.agents:
        *_, infos = env.step({"agent_2": 0})
    assert not infos["agent_2"]["on_road"] and not infos["agent_2"]["crashed"]
    assert env.core.controlled_vehicles[2] not in env.core.road.vehicles
    assert first in env.core.road.vehicles and second in env.core.road.vehicles and first.crashed


def test_redrawn_agents_keep_clear_of_the_traffic_all_around_the_circuit():
    """Agents after the first, drawn again by ind_sb3, start 20 m from the traffic too (the contract checks the
    distances between agents), on every part of the circuit."""
    env = make_env(ENV_ID, config={**MORE_TRAFFIC, "controlled_vehicles": 4})
    lanes = set()
    for seed in range(60):
        env.reset(seed=seed)
        agents = env.core.controlled_vehicles
        traffic = [v for v in env.core.road.vehicles if v not in agents]
        assert traffic
        for vehicle in agents[1:]:
            assert min(np.linalg.norm(vehicle.position - v.position) for v in traffic) >= 20
            lanes.add(vehicle.lane_index[:2])
    assert len(lanes) >= 8  # all around the circuit, short segments included


def test_idm_baseline_laps():
    env = make_env(ENV_ID, config={"controlled_vehicles": 2})
    policy = IDMPolicy()
    obs, _ = env.reset(seed=1)
    policy.reset(env)
    visited: list[set] = [set(), set()]
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(policy.act(env, obs))
        for i, vehicle in enumerate(env.core.controlled_vehicles):
            visited[i].add(vehicle.lane_index[:2])
    assert all(truncations.values()) and not any(terminations.values())
    assert all(len(segments) == 9 for segments in visited)  # every segment of the circuit
    for agent, info in infos.items():
        assert 348 < info["distance"] <= 10 * env.core.config["duration"]  # more than a lap of the inner lane
        assert rewards[agent] > 0.5


def test_distance_follows_the_curves():
    """The distance (summed straight 2 m steps) is the path length even on the tightest turn a car can take."""
    env = make_env(ENV_ID, config={"controlled_vehicles": 1, "terminate_off_road": False})
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, infos = env.step({"agent_0": 4})  # full left lock: a circle of about 5.6 m radius
    assert env.core.controlled_vehicles[0].speed == 10
    assert infos["agent_0"]["distance"] == pytest.approx(10 * 10 / env.core.config["policy_frequency"], rel=0.01)


def test_only_the_listed_baselines_apply(tmp_path, capsys):
    exp = load_experiment(base={"env_id": ENV_ID, "episodes": 1})
    for name in ("idle", "slower"):
        with pytest.raises(
            ConfigError, match=f"baseline '{name}' does not apply to racetrack-v0.*accepted there: random, idm"
        ):
            evaluate_baseline(name, exp, episodes=1)
    config = tmp_path / "racetrack.yaml"
    config.write_text("name: rt\nenv_id: racetrack-v0\nepisodes: 1\n")
    assert evaluate_main(["--baseline", "idle", "--config", str(config), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "baseline 'idle' does not apply to racetrack-v0" in err and err.count("\n") == 1
    with pytest.raises(ConfigError, match="method slower: baseline 'slower' does not apply"):
        plan(build_parser().parse_args(["--config", str(config), "--algos", "random", "slower"]))
    # By default the benchmark runs the scenario's own baselines, and every registered learner of discrete actions.
    methods = {cell.method for cell in plan(build_parser().parse_args(["--config", str(config), "--seeds", "0"]))}
    discrete = [name for name, algo in ALGORITHMS.items() if algo.discrete]
    learners = {m for m, algo in {**independent_methods(), **shared_methods()}.items() if algo in discrete}
    assert methods == {*learners, "random", "idm"}
    assert {"idqn", "ps-qrdqn", "ippo"} <= methods and not methods & {"isac", "ps-td3", "iddpg"}
