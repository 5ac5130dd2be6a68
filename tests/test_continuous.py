"""Continuous actions (highway-env's ``ContinuousAction``) on racetrack and highway: stock equality with one agent,
each agent's reward with its own action against a hand-written reference, the baselines that apply, the registry's
action spaces and refusals, the continuous learners' fidelity to their library's ``learn()``, mixed runs,
checkpoints, parameter sharing, evaluation, replay and video."""

from __future__ import annotations

import gymnasium
import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from gymnasium import spaces
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.noise import NormalActionNoise

from ind_sb3.benchmark.cli import build_parser, plan
from ind_sb3.config import ConfigError, evaluation_seeds
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.evaluate import main as evaluate_main
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.policies import ModelPolicy, RandomPolicy, check_baseline
from ind_sb3.evaluation.runs import evaluate_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import build_model, model_kwargs, sb3_kwargs
from ind_sb3.learners.algorithms import ALGORITHMS, independent_methods, shared_methods
from ind_sb3.learners.checkpoint import latest_checkpoint
from ind_sb3.learners.training import _SpacesVecEnv, train
from ind_sb3.replay import main as replay_main
from ind_sb3.run import main as run_main

from .helpers import PROJECT_ROOT, compare_with_stock, resumed_after_interrupt, stock_single_agent_config

CONTINUOUS = {"action": {"type": "ContinuousAction"}}
#: Racetrack with highway-env's own action (steering only), shorter episodes.
RACETRACK = {**CONTINUOUS, "duration": 20}
#: Light highway traffic with throttle and steering.
HIGHWAY = {**CONTINUOUS, "vehicles_count": 6, "vehicles_density": 1, "duration": 8}
OFF_POLICY = {"learning_starts": 20, "batch_size": 8, "buffer_size": 500, "train_freq": 3}
HYPERPARAMS = {
    "sac": OFF_POLICY,
    "td3": OFF_POLICY,
    "ddpg": OFF_POLICY,
    "ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 2},
    "a2c": {"n_steps": 8},
}
#: The library classes the one-agent runs are checked against, written out rather than taken from the registry.
LIBRARY_CLASSES = {"sac": SAC, "td3": TD3, "ddpg": DDPG, "ppo": PPO, "a2c": A2C}


def uniform(rng: np.random.Generator, size: int, low: float = -1.2, high: float = 1.2):
    """Actions a little beyond the box too (highway-env clips them; the racetrack's reward reads them unclipped)."""
    return lambda: rng.uniform(low, high, size).astype(np.float32)


# ---- the env ----------------------------------------------------------------------------------------------


def test_racetrack_continuous_action_keeps_highway_envs_own_options():
    config = validate_env_config("racetrack-v0", CONTINUOUS)
    stock = gymnasium.make("racetrack-v0").unwrapped.config["action"]
    assert stock["type"] == "ContinuousAction" and stock["longitudinal"] is False and stock["lateral"] is True
    assert config["action"] == {"type": "ContinuousAction", "longitudinal": False, "lateral": True}
    both = validate_env_config("racetrack-v0", {"action": {"type": "ContinuousAction", "longitudinal": True}})
    assert both["action"]["longitudinal"] is True
    env = make_env("racetrack-v0", both)
    assert env.action_space("agent_0") == spaces.Box(-1.0, 1.0, (2,), np.float32)
    # The discrete default is unchanged.
    assert validate_env_config("racetrack-v0", {})["action"]["type"] == "DiscreteAction"


@pytest.mark.parametrize(
    ("env_id", "config", "size", "low", "high"),
    [("racetrack-v0", {}, 1, -0.6, 1.1), ("highway-v0", HIGHWAY, 2, -1.2, 1.2)],  # the circuit turns left
)
@pytest.mark.parametrize("fast", [True, False])
def test_one_agent_equals_stock_with_continuous_actions(env_id, config, size, low, high, fast):
    env = make_env(
        env_id, {**config, **CONTINUOUS, "controlled_vehicles": 1}, fast_observation=fast, fast_simulation=fast
    )
    assert env.action_space("agent_0").shape == (size,)
    stock = gymnasium.make(env_id, config=stock_single_agent_config(env.env_config))
    rng = np.random.default_rng(4)
    infos = compare_with_stock(env, stock, [0, 1, 2], uniform(rng, size, low, high), lambda action: action)
    assert sum(info["distance"] for info in infos) > 30


def racetrack_reference(env, index: int, action: np.ndarray) -> float:
    """highway-env's racetrack reward written out for controlled vehicle ``index`` and its own continuous action."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    _, lateral = vehicle.lane.local_coordinates(vehicle.position)
    raw = (
        cfg["lane_centering_reward"] / (1 + cfg["lane_centering_cost"] * lateral**2)
        + cfg["action_reward"] * float(np.sqrt(np.sum(np.square(action.astype(float)))))
        + cfg["collision_reward"] * float(vehicle.crashed)
    )
    return (raw - cfg["collision_reward"]) / (1 - cfg["collision_reward"]) * float(vehicle.on_road)


def highway_reference(env, index: int) -> float:
    """highway-env's highway reward written out for controlled vehicle ``index`` (no action term): a continuous
    vehicle has no target lane, so the right-lane term reads the lane it is in."""
    cfg = env.core.config
    vehicle = env.core.controlled_vehicles[index]
    lanes = len(env.core.road.network.all_side_lanes(vehicle.lane_index))
    low, high = cfg["reward_speed_range"]
    speed = min(max((vehicle.speed * np.cos(vehicle.heading) - low) / (high - low), 0.0), 1.0)
    raw = (
        cfg["collision_reward"] * float(vehicle.crashed)
        + cfg["right_lane_reward"] * vehicle.lane_index[2] / max(lanes - 1, 1)
        + cfg["high_speed_reward"] * speed
    )
    best = cfg["high_speed_reward"] + cfg["right_lane_reward"]
    return (raw - cfg["collision_reward"]) / (best - cfg["collision_reward"]) * float(vehicle.on_road)


@pytest.mark.parametrize(("env_id", "config"), [("racetrack-v0", RACETRACK), ("highway-v0", HIGHWAY)])
def test_every_agent_gets_its_own_reference_reward(env_id, config):
    env = make_env(env_id, config)
    size = env.action_space("agent_0").shape[0]
    rng = np.random.default_rng(5)
    steps = after_other_done = 0
    for seed in range(4):
        env.reset(seed=seed)
        while env.agents:
            # Each agent's action differs from the others' (the stock env would take the joint action's norm).
            actions = {a: rng.uniform(-1.2, 1.2, size).astype(np.float32) for a in env.agents}
            already_done = len(env.agents) < len(env.possible_agents)
            _, rewards, terminations, _, _ = env.step(actions)
            for agent, reward in rewards.items():
                index = int(agent.split("_")[1])
                if env_id == "racetrack-v0":
                    expected = racetrack_reference(env, index, actions[agent])
                else:
                    expected = highway_reference(env, index)
                assert reward == pytest.approx(expected, abs=1e-6)
                vehicle = env.core.controlled_vehicles[index]
                off_road = env_id == "racetrack-v0" and not vehicle.on_road
                assert terminations[agent] == (vehicle.crashed or off_road)
                steps += 1
                after_other_done += already_done
    assert steps > 60 and after_other_done > 5


# ---- baselines --------------------------------------------------------------------------------------------


def test_random_baseline_samples_the_box_uniformly_and_seeded():
    env = make_env("highway-v0", HIGHWAY)
    obs, _ = env.reset(seed=0)
    draws = [RandomPolicy(7).act(env, obs) for _ in range(2)]
    assert all(np.array_equal(draws[0][a], draws[1][a]) for a in obs)  # seeded
    policy = RandomPolicy(7)
    samples = np.array([action for _ in range(400) for action in policy.act(env, obs).values()])
    assert samples.shape == (1200, 2) and samples.dtype == np.float32
    assert samples.min() >= -1 and samples.max() <= 1
    # Uniform on [-1, 1]: mean 0, standard deviation 1/sqrt(3), each dimension on its own.
    assert np.abs(samples.mean(axis=0)).max() < 0.06
    assert np.abs(samples.std(axis=0) - 1 / np.sqrt(3)).max() < 0.03
    assert abs(np.corrcoef(samples.T)[0, 1]) < 0.08
    # The discrete baseline draws what it drew before.
    discrete = make_env("highway-v0", {"vehicles_count": 6})
    obs, _ = discrete.reset(seed=0)
    expected = np.random.default_rng(7).integers(5, size=3)
    assert list(RandomPolicy(7).act(discrete, obs).values()) == [int(i) for i in expected]


@pytest.mark.parametrize("name", ["idle", "slower"])
def test_meta_action_baselines_are_refused_in_one_line(name):
    exp = load_experiment(base={"env": HIGHWAY, "algo": "sac", "episodes": 1})
    with pytest.raises(ConfigError) as info:
        evaluate_baseline(name, exp, episodes=1)
    message = str(info.value)
    assert message == (
        f"baseline {name!r} drives a meta-action, and highway-v0's action.type 'ContinuousAction' has none; "
        "accepted there: random, idm"
    )
    check_baseline(name, "highway-v0", load_experiment(base={"episodes": 1}).env)  # discrete: accepted


@pytest.mark.parametrize(("env_id", "config"), [("racetrack-v0", RACETRACK), ("highway-v0", HIGHWAY)])
def test_idm_drives_itself_with_continuous_actions(env_id, config):
    exp = load_experiment(base={"env_id": env_id, "env": config, "algo": "sac", "episodes": 1})
    result, _ = evaluate_baseline("idm", exp, episodes=2)
    frame = result.frame()
    assert len(frame) == 2 * 3
    # IDM/MOBIL drives most of its vehicles to the time limit, and scores far above random steering and throttle
    # (which leave the racetrack, and on the highway drive below the reward's speed range).
    random_frame = evaluate_baseline("random", exp, episodes=2)[0].frame()
    assert frame["success"].mean() >= 2 / 3
    assert frame["score"].mean() > 2 * random_frame["score"].mean()


# ---- the registry -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_registry_action_spaces_are_what_the_library_takes(algo):
    observation = spaces.Box(-1.0, 1.0, (5, 5), np.float32)
    for kind, action in (("discrete", spaces.Discrete(3)), ("continuous", spaces.Box(-1.0, 1.0, (2,), np.float32))):
        takes = kind in ALGORITHMS[algo].action_spaces
        if takes:
            build_model(algo, _SpacesVecEnv(1, observation, action), seed=0)
            continue
        with pytest.raises(ConfigError, match="only supports"):
            build_model(algo, _SpacesVecEnv(1, observation, action), seed=0)


@pytest.mark.parametrize(
    ("env_id", "env", "algo", "wrong", "message"),
    [
        (
            "racetrack-v0",
            CONTINUOUS,
            "dqn",
            "dqn",
            "dqn takes discrete actions, but racetrack-v0's action.type 'ContinuousAction' gives continuous ones; "
            "accepted there: ppo, a2c, trpo, recurrentppo, sac, td3, ddpg",
        ),
        ("highway-v0", HIGHWAY, "ppo,qrdqn,ppo", "qrdqn", "qrdqn takes discrete actions, but highway-v0's"),
        (
            "racetrack-v0",
            {},
            "sac",
            "sac",
            "sac takes continuous actions, but racetrack-v0's action.type 'DiscreteAction' gives discrete ones",
        ),
        ("highway-v0", {}, "td3", "td3", "accepted there: dqn, ppo, qrdqn, a2c, trpo, recurrentppo"),
        ("highway-v0", {}, "ddpg,dqn,dqn", "ddpg", "ddpg takes continuous actions"),
    ],
)
def test_an_algorithm_on_the_wrong_actions_is_refused_before_anything_is_written(
    env_id, env, algo, wrong, message, tmp_path, capsys
):
    with pytest.raises(ConfigError) as info:
        load_experiment(base={"env_id": env_id, "env": env, "algo": algo, "episodes": 1})
    assert message in str(info.value) and "\n" not in str(info.value)
    config = tmp_path / "exp.yaml"
    config.write_text(yaml.safe_dump({"name": "x", "env_id": env_id, "env": env, "episodes": 1}))
    out = tmp_path / "runs"
    assert run_main(["--config", str(config), "--algo", algo, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not out.exists()
    for method in (f"i{wrong}", f"ps-{wrong}"):
        with pytest.raises(ConfigError, match=f"{wrong} takes"):
            plan(build_parser().parse_args(["--config", str(config), "--algos", method, "--seeds", "0"]))


def test_a_benchmark_runs_the_learners_and_baselines_that_take_the_actions():
    config = PROJECT_ROOT / "experiments" / "racetrack_continuous.yaml"
    methods = {cell.method for cell in plan(build_parser().parse_args(["--config", str(config), "--seeds", "0"]))}
    continuous = [name for name, algo in ALGORITHMS.items() if algo.continuous]
    assert methods == {
        *(m for m, a in independent_methods().items() if a in continuous),
        *(m for m, a in shared_methods().items() if a in continuous),
        "random",
        "idm",
    }
    assert {"isac", "itd3", "iddpg", "ippo", "ps-sac", "ps-td3", "ps-ppo"} <= methods
    assert not methods & {"idqn", "iqrdqn", "ps-dqn", "idle", "slower"}


def test_the_experiment_is_racetrack_with_highway_envs_continuous_steering():
    exp = load_experiment(PROJECT_ROOT / "experiments" / "racetrack_continuous.yaml")
    assert exp.env_id == "racetrack-v0"
    assert exp.env == validate_env_config("racetrack-v0", CONTINUOUS)
    assert exp.env["action"] == {"type": "ContinuousAction", "longitudinal": False, "lateral": True}


def test_td3_noise_is_data_built_into_the_librarys_noise():
    kwargs = model_kwargs("td3", {"noise_std": 0.3})
    assert kwargs["noise_type"] == "normal" and kwargs["noise_std"] == 0.3  # what a run folder records
    built = sb3_kwargs(kwargs, spaces.Box(-1.0, 1.0, (2,), np.float32))
    noise = built["action_noise"]
    assert isinstance(noise, NormalActionNoise) and "noise_type" not in built
    assert np.array_equal(noise._mu, np.zeros(2)) and np.array_equal(noise._sigma, np.full(2, 0.3))
    assert "action_noise" not in sb3_kwargs(model_kwargs("td3", {"noise_type": None}), spaces.Box(-1, 1, (1,)))
    for bad, message in (
        ({"noise_type": "pink"}, "one of normal, ornstein-uhlenbeck, or null"),
        ({"noise_std": -1}, "must be in [0, inf]"),
        ({"action_noise": 0.1}, "unknown td3 hyperparameter 'action_noise'"),
    ):
        with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
            load_experiment(
                base={
                    "env_id": "racetrack-v0",
                    "env": CONTINUOUS,
                    "algo": "td3",
                    "episodes": 1,
                    "hyperparams": {"td3": bad},
                }
            )


# ---- fidelity ---------------------------------------------------------------------------------------------


def experiment(algo: str, env: dict, **budget):
    return load_experiment(
        base={
            "name": "t",
            "env_id": "racetrack-v0",
            "env": env,
            "algo": algo,
            "seed": 3,
            "hyperparams": HYPERPARAMS,
            **budget,
        }
    )


def state_dicts_equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.mark.parametrize(("algo", "timesteps"), [("sac", 90), ("td3", 90), ("ddpg", 90), ("ppo", 70), ("a2c", 70)])
def test_one_agent_run_is_the_librarys_learn_on_the_stock_continuous_racetrack(algo, timesteps, one_torch_thread):
    exp = experiment(algo, {**CONTINUOUS, "controlled_vehicles": 1}, timesteps=timesteps)
    result = train(exp)
    ours = result.models["agent_0"]
    assert result.progress.episodes >= 2
    stock_env = gymnasium.make("racetrack-v0", config=stock_single_agent_config(exp.env))
    kwargs = sb3_kwargs(model_kwargs(algo, HYPERPARAMS[algo], scenario="racetrack"), stock_env.action_space)
    stock = LIBRARY_CLASSES[algo]("MlpPolicy", stock_env, seed=exp.seed, device="cpu", **kwargs)
    stock.learn(total_timesteps=timesteps)
    assert ours.num_timesteps == stock.num_timesteps
    assert ours._n_updates == stock._n_updates > 0
    assert state_dicts_equal(ours.policy, stock.policy)
    if algo == "sac":  # the learned entropy coefficient too
        assert torch.equal(ours.log_ent_coef, stock.log_ent_coef)
    fresh = LIBRARY_CLASSES[algo]("MlpPolicy", stock_env, seed=exp.seed, device="cpu", **kwargs)
    assert not state_dicts_equal(ours.policy, fresh.policy)


def test_resumed_continuous_run_equals_uninterrupted_run(tmp_path, one_torch_thread):
    """sac, td3, ddpg (train_freq 3: a checkpoint falls inside a collection phase), interrupted after episode 4 and
    resumed from the checkpoint at episode 3: same weights, optimiser states, entropy coefficient, counters."""
    env = {**CONTINUOUS, "duration": 6}
    uninterrupted = train(experiment("sac,td3,ddpg", env, episodes=8))
    resumed = resumed_after_interrupt(lambda: experiment("sac,td3,ddpg", env, episodes=8), tmp_path)
    assert resumed.progress.env_steps == uninterrupted.progress.env_steps
    for agent, model in uninterrupted.models.items():
        other = resumed.models[agent]
        assert type(other) is type(model)
        assert other.num_timesteps == model.num_timesteps and other._n_updates == model._n_updates > 0
        assert state_dicts_equal(other.policy, model.policy), agent
        for optimizer in ("actor", "critic"):
            a, b = getattr(other, optimizer).optimizer.state_dict(), getattr(model, optimizer).optimizer.state_dict()
            assert all(torch.equal(a["state"][k]["exp_avg"], b["state"][k]["exp_avg"]) for k in a["state"])
        if isinstance(model, SAC):
            assert torch.equal(other.log_ent_coef, model.log_ent_coef)
            a, b = other.ent_coef_optimizer.state_dict(), model.ent_coef_optimizer.state_dict()
            assert torch.equal(a["state"][0]["exp_avg_sq"], b["state"][0]["exp_avg_sq"])
    tail = [r.__dict__ for r in uninterrupted.records if r.episode >= 3]
    assert [r.__dict__ for r in resumed.records] == tail


#: Racetrack's steering only (three agents) and highway's throttle and steering (two agents), for the on-policy
#: resume below: PPO's 32-step and A2C's 8-step rollouts are cut by the checkpoint after episode 3.
ON_POLICY_RESUMES = [
    ("ppo,a2c,ppo", "racetrack-v0", {**CONTINUOUS, "duration": 6}),
    ("a2c,ppo", "highway-v0", {**HIGHWAY, "controlled_vehicles": 2}),
]


@pytest.mark.parametrize(("algo", "env_id", "env"), ON_POLICY_RESUMES, ids=["racetrack", "highway"])
def test_an_interrupted_continuous_on_policy_run_continues_bit_for_bit_with_resume(
    tmp_path, monkeypatch, algo, env_id, env
):
    """PPO and A2C on a Box action space, stopped by Ctrl-C after episode 4 and continued by ``run --resume`` from
    the checkpoint at episode 3 (inside a rollout: the pending step's raw Gaussian sample and the clipped action it
    sent): the episode rows, final weights and timesteps of the uninterrupted run."""
    import ind_sb3.run as run_module

    config = tmp_path / "resume.yaml"
    data = {
        "name": "t",
        "env_id": env_id,
        "env": env,
        "algo": algo,
        "seed": 3,
        "episodes": 8,
        "hyperparams": HYPERPARAMS,
    }
    config.write_text(yaml.safe_dump(data))
    args = ["--config", str(config), "--no-progress"]
    assert run_main([*args, "--out", str(tmp_path / "reference"), "--checkpoint-every", "0"]) == 0

    class CtrlCAfterFour(run_module._ProgressBar):
        def __call__(self, records, progress):
            super().__call__(records, progress)
            if progress.episodes == 4:
                raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "_ProgressBar", CtrlCAfterFour)
    assert run_main([*args, "--out", str(tmp_path / "stopped"), "--checkpoint-every", "3"]) == 130
    monkeypatch.undo()
    (run_dir,) = (tmp_path / "stopped").iterdir()
    checkpoint = latest_checkpoint(run_dir)
    assert checkpoint is not None and checkpoint.name == "episode_000003"
    at_checkpoint = yaml.safe_load((checkpoint / "manifest.yaml").read_text())["agent_timesteps"]
    rollouts = {"ppo": HYPERPARAMS["ppo"]["n_steps"], "a2c": HYPERPARAMS["a2c"]["n_steps"]}
    agent_algos = dict(zip(sorted(at_checkpoint), algo.split(","), strict=True))
    assert any(steps % rollouts[agent_algos[agent]] for agent, steps in at_checkpoint.items())  # a rollout cut

    assert run_main(["--resume", str(run_dir), "--no-progress"]) == 0
    (reference_dir,) = (tmp_path / "reference").iterdir()
    pd.testing.assert_frame_equal(pd.read_csv(run_dir / "episodes.csv"), pd.read_csv(reference_dir / "episodes.csv"))
    summary, reference = (yaml.safe_load((d / "summary.yaml").read_text()) for d in (run_dir, reference_dir))
    assert summary["agent_timesteps"] == reference["agent_timesteps"] and summary["interrupted"] is False
    for agent, name in agent_algos.items():
        ours, theirs = (
            LIBRARY_CLASSES[name].load(d / "models" / f"{agent}.zip", device="cpu") for d in (run_dir, reference_dir)
        )
        assert isinstance(ours.action_space, spaces.Box)
        assert ours.num_timesteps == theirs.num_timesteps and ours._n_updates == theirs._n_updates > 0
        assert state_dicts_equal(ours.policy, theirs.policy), agent
        a, b = ours.policy.optimizer.state_dict(), theirs.policy.optimizer.state_dict()
        assert a["state"].keys() == b["state"].keys() and all(
            torch.equal(a["state"][k][moment], b["state"][k][moment]) for k in a["state"] for moment in a["state"][k]
        ), agent


def test_mixed_continuous_learners_train_and_their_records_evaluate(tmp_path, capsys):
    """sac, td3 and ppo on one racetrack: each model trains on its own agent; evaluation, replay and video of the
    run folder act with arrays."""
    args = ["--config", str(PROJECT_ROOT / "experiments" / "racetrack_continuous.yaml"), "--algo", "sac,td3,ppo"]
    args += ["--episodes", "3", "--out", str(tmp_path), "--no-progress", "--set", "env.duration=4"]
    for algo in ("sac", "td3"):
        args += ["--set", f"{algo}.learning_starts=10"]
    args += ["--set", "ppo.n_steps=16", "--set", "ppo.batch_size=8"]
    assert run_main(args) == 0
    (run_dir,) = tmp_path.iterdir()
    episodes = pd.read_csv(run_dir / "episodes.csv")
    assert set(episodes["algo"]) == {"sac", "td3", "ppo"}
    assert evaluate_main([str(run_dir), "--episodes", "2", "--video"]) == 0
    rows = pd.read_csv(run_dir / "eval" / "seed0__ep2" / "eval.csv")
    assert len(rows) == 6 and (run_dir / "eval" / "seed0__ep2" / "eval.mp4").stat().st_size > 0
    capsys.readouterr()
    assert replay_main([str(run_dir), "--episode", "1", "--last", "0"]) == 0
    trace = pd.read_csv(run_dir / "replay" / "seed0__episode1" / "trace.csv", dtype={"action": str})
    assert trace["action"].str.fullmatch(r"[+-]\d\.\d{3}").all()  # one steering value per step
    scores = trace.groupby("agent")["reward"].sum()
    for row in rows[rows["episode"] == 1].itertuples():
        assert scores[row.agent] == pytest.approx(row.score, abs=1e-5)


def test_model_policy_acts_with_arrays_of_the_action_box():
    exp = experiment("sac", RACETRACK, episodes=1)
    env = make_env(exp.env_id, exp.env)
    models = {
        a: build_model("sac", _SpacesVecEnv(1, env.observation_space(a), env.action_space(a)), seed=0)
        for a in env.possible_agents
    }
    obs, _ = env.reset(seed=0)
    actions = ModelPolicy(models, "isac").act(env, obs)
    assert all(a.shape == (1,) and a.dtype == np.float32 and -1 <= a[0] <= 1 for a in actions.values())
    frame = evaluate_policy(ModelPolicy(models, "isac"), env, evaluation_seeds(0, 1)).frame()
    assert len(frame) == 3


@pytest.mark.parametrize("algo", ["sac", "td3", "ddpg", "ppo"])
def test_parameter_sharing_with_continuous_actions(algo):
    off_policy = {"learning_starts": 10, "batch_size": 8}
    hyperparams = {"sac": off_policy, "td3": off_policy, "ddpg": off_policy, "ppo": {"n_steps": 16, "batch_size": 16}}
    exp = load_experiment(
        base={
            "name": "t",
            "env_id": "racetrack-v0",
            "env": {**CONTINUOUS, "duration": 4},
            "algo": algo,
            "seed": 1,
            "episodes": 3,
            "hyperparams": {algo: hyperparams[algo]},
        }
    )
    result = train(exp, shared=True)
    model = result.models["agent_0"]
    assert all(m is model for m in result.models.values()) and isinstance(model.action_space, spaces.Box)
    assert result.progress.episodes == 3 and len(result.records) == 9
    assert model.num_timesteps > 0 and model._n_updates > 0
