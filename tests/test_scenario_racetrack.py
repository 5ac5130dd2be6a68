"""racetrack-v0: each agent's reward with its own continuous action, stock equality with one agent, spawning,
off-road agents leaving the track, the baselines that apply, and the coordinator's fidelity to SB3's learn()."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from stable_baselines3 import DQN

from ind_sb3.benchmark.cli import build_parser, plan
from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.evaluate import main as evaluate_main
from ind_sb3.evaluation.policies import IDMPolicy
from ind_sb3.evaluation.runs import evaluate_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import model_kwargs
from ind_sb3.learners.algorithms import ALGORITHMS, independent_methods, shared_methods
from ind_sb3.learners.training import train

from .conftest import check_scenario_env, compare_with_stock, stock_single_agent_config
from .helpers import PROJECT_ROOT

#: DiscreteAction's five steering values (the default actions_per_axis), on ContinuousAction's [-1, 1] scale.
STEERING = (-1.0, -0.5, 0.0, 0.5, 1.0)
SHORT = {"duration": 20}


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


class SteeringIndex(gymnasium.ActionWrapper):
    """The stock continuous racetrack driven by DiscreteAction's indices (for SB3's DQN)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.action_space = gymnasium.spaces.Discrete(len(STEERING))

    def action(self, action: int) -> np.ndarray:
        return np.array([STEERING[int(action)]], dtype=np.float32)


def test_pettingzoo_api_seed_and_fast_paths():
    check_scenario_env("racetrack-v0", SHORT, num_cycles=40, seeds=[0, 1, 2])


def test_make_env_with_three_agents():
    env = make_env("racetrack-v0", config={"controlled_vehicles": 3})
    obs, _ = env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1", "agent_2"]
    assert obs["agent_0"].shape == (5, 9)
    assert env.action_space("agent_0").n == 5
    assert env.scenario.idle_action() == 2  # straight ahead


@pytest.mark.parametrize("fast", [True, False])
def test_one_agent_equals_stock_racetrack_with_continuous_actions(fast):
    env = make_env("racetrack-v0", config={"controlled_vehicles": 1}, fast_observation=fast, fast_simulation=fast)
    stock = gymnasium.make("racetrack-v0", config=stock_continuous_config(env.env_config))
    rng = np.random.default_rng(3)
    infos = compare_with_stock(
        env,
        stock,
        [0, 1, 2, 3],
        lambda: int(rng.choice(5, p=[0.1, 0.2, 0.2, 0.3, 0.2])),  # the circuit turns left
        lambda action: np.array([STEERING[action]], dtype=np.float32),
    )
    assert sum(info["distance"] for info in infos) > 50  # 25 steps and more


def test_every_agent_gets_its_own_reference_reward_and_end():
    env = make_env("racetrack-v0", config=SHORT)
    rng = np.random.default_rng(2)
    after_other_done = 0
    for seed in range(6):
        env.reset(seed=seed)
        if seed == 0:  # agent 1 right in front of agent 0: both crash, agent 2 drives on
            first, second = env.core.controlled_vehicles[:2]
            second.position = first.lane.position(first.lane.local_coordinates(first.position)[0] + 2.0, 0.0)
            second.heading = first.heading
        while env.agents:
            actions = {a: int(rng.choice(5, p=[0.1, 0.2, 0.2, 0.3, 0.2])) for a in env.agents}
            already_done = len(env.agents) < len(env.possible_agents)
            _, rewards, terminations, _, infos = env.step(actions)
            for agent, reward in rewards.items():
                index = int(agent.split("_")[1])
                vehicle = env.core.controlled_vehicles[index]
                # highway-env computes the action term in the action's float32 (as the stock env does).
                assert reward == pytest.approx(reference_reward(env, index, actions[agent]), abs=1e-6)
                assert terminations[agent] == (vehicle.crashed or not vehicle.on_road)
                after_other_done += already_done
            if seed == 0 and env._steps == 1:
                assert terminations["agent_0"] and terminations["agent_1"] and infos["agent_0"]["crashed"]
    assert after_other_done > 10


def test_off_road_agents_leave_the_track_crashed_ones_stay():
    env = make_env("racetrack-v0", config=SHORT)
    env.reset(seed=0)
    first, second = env.core.controlled_vehicles[:2]
    second.position = first.lane.position(first.lane.local_coordinates(first.position)[0] + 2.0, 0.0)
    second.heading = first.heading
    env.step({"agent_0": 2, "agent_1": 2, "agent_2": 0})  # agent 2 steers hard right
    while "agent_2" in env.agents:
        *_, infos = env.step({"agent_2": 0})
    assert not infos["agent_2"]["on_road"] and not infos["agent_2"]["crashed"]
    assert env.core.controlled_vehicles[2] not in env.core.road.vehicles
    assert first in env.core.road.vehicles and second in env.core.road.vehicles and first.crashed


def test_agents_spawn_on_the_road_apart():
    env = make_env("racetrack-v0", config={"controlled_vehicles": 4, "other_vehicles": 3})
    lanes = set()
    for seed in range(60):
        env.reset(seed=seed)
        agents = env.core.controlled_vehicles
        assert all(v.on_road for v in agents)
        for vehicle in agents[1:]:
            others = [v for v in env.core.road.vehicles if v is not vehicle]
            assert min(np.linalg.norm(vehicle.position - v.position) for v in others) >= 20
            lanes.add(vehicle.lane_index[:2])
    assert len(lanes) >= 8  # all around the circuit, short segments included


def test_idm_baseline_laps():
    env = make_env("racetrack-v0", config={"controlled_vehicles": 2})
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
    env = make_env("racetrack-v0", config={"controlled_vehicles": 1, "terminate_off_road": False})
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, infos = env.step({"agent_0": 4})  # full left lock: a circle of about 5.6 m radius
    assert env.core.controlled_vehicles[0].speed == 10
    assert infos["agent_0"]["distance"] == pytest.approx(10 * 10 / env.core.config["policy_frequency"], rel=0.01)


def test_only_the_listed_baselines_apply(tmp_path, capsys):
    exp = load_experiment(base={"env_id": "racetrack-v0", "episodes": 1})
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


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"action": {"type": "OccupancyGrid"}}, "action.type must be 'DiscreteAction' or 'ContinuousAction' on"),
        ({"action": {"type": "ContinuousAction"}}, "dqn takes discrete actions, but racetrack-v0's action.type"),
        ({"action": {"type": "DiscreteMetaAction"}}, "DiscreteAction is highway-env's quantised ContinuousAction"),
        ({"action": {"actions_per_axis": 4}}, "action.actions_per_axis must be an odd integer >= 3"),
        ({"observation": {"type": "OccupancyGrid"}}, "observation.type must be 'Kinematics'"),
    ],
)
def test_bad_config_is_one_line(config, message):
    with pytest.raises(ConfigError) as info:
        load_experiment(base={"env_id": "racetrack-v0", "env": config, "algo": "dqn", "episodes": 1})
    assert message in str(info.value) and "\n" not in str(info.value)


def test_one_agent_dqn_run_is_sb3_learn_on_the_stock_racetrack(one_torch_thread):
    """With one agent the coordinator computes what SB3's learn() computes on the stock continuous racetrack."""
    hyperparams = {"learning_starts": 20, "batch_size": 8, "target_update_interval": 10, "buffer_size": 500}
    exp = load_experiment(
        base={
            "env_id": "racetrack-v0",
            "env": {"controlled_vehicles": 1},
            "algo": "dqn",
            "seed": 3,
            "timesteps": 80,
            "hyperparams": {"dqn": hyperparams},
        }
    )
    result = train(exp)
    ours = result.models["agent_0"]
    assert result.progress.episodes >= 2
    stock_env = SteeringIndex(gymnasium.make("racetrack-v0", config=stock_continuous_config(exp.env)))
    stock = DQN("MlpPolicy", stock_env, seed=exp.seed, device="cpu", **model_kwargs("dqn", hyperparams))
    stock.learn(total_timesteps=80)
    assert ours.num_timesteps == stock.num_timesteps
    assert ours._n_updates == stock._n_updates > 0
    ours_state, stock_state = ours.policy.state_dict(), stock.policy.state_dict()
    assert ours_state.keys() == stock_state.keys()
    assert all(np.array_equal(ours_state[k].numpy(), stock_state[k].numpy()) for k in ours_state)


def test_experiment_yaml_is_the_scenario_default():
    exp = load_experiment(PROJECT_ROOT / "experiments/racetrack.yaml")
    assert exp.env_id == "racetrack-v0" and exp.env == validate_env_config("racetrack-v0", {})
