"""Evaluation: metrics against hand-computed episodes, baselines, run folders, video, CLI errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml

from ind_sb3.config import EVAL_SEED_BASE, evaluation_seeds
from ind_sb3.envs.multi_agent import make_env
from ind_sb3.envs.rules import RulesWrapper
from ind_sb3.evaluate import main
from ind_sb3.evaluation import runs
from ind_sb3.evaluation.loop import evaluate_policy, summarize_episodes
from ind_sb3.evaluation.policies import IDMPolicy, RandomPolicy
from ind_sb3.evaluation.runs import evaluate_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.results.metrics import EpisodeTracker
from ind_sb3.run import main as run_main

SMALL = {"vehicles_count": 5, "duration": 6}


def _info(speed, crashed=False, spawn=False, distance=0.0, right=False):
    return {
        "speed": speed,
        "crashed": crashed,
        "spawn_crash": spawn,
        "distance": distance,
        "right_lane": right,
    }


def test_tracker_and_summary_match_a_hand_computed_episode():
    tracker = EpisodeTracker(["agent_0", "agent_1"], {"agent_0": "dqn", "agent_1": "ppo"})
    tracker.reset()
    # agent_1 crashes in the first step (a spawn crash); agent_0 drives 3 steps to the time limit.
    done = tracker.step(
        {"agent_0": 0.5, "agent_1": 0.0},
        {"agent_0": False, "agent_1": True},
        {"agent_0": False, "agent_1": False},
        {"agent_0": _info(20, right=True), "agent_1": _info(10, True, True, 3.0)},
    )
    assert [r.agent for r in done] == ["agent_1"]
    tracker.step({"agent_0": 0.7}, {"agent_0": False}, {"agent_0": False}, {"agent_0": _info(24, right=True)})
    tracker.step({"agent_0": 0.9}, {"agent_0": False}, {"agent_0": True}, {"agent_0": _info(28, distance=70.0)})
    a0, a1 = tracker.records
    assert (a0.score, a0.length, a0.crashed, a0.truncated) == (pytest.approx(2.1), 3, False, True)
    assert a0.mean_speed == pytest.approx(24.0) and a0.right_lane_share == pytest.approx(2 / 3)
    assert a0.distance == 70.0 and a0.avg_reward == pytest.approx(0.7)
    assert (a1.score, a1.length, a1.crashed, a1.spawn_crash, a1.truncated) == (0.0, 1, True, True, False)

    second = EpisodeTracker(["agent_0", "agent_1"], {"agent_0": "dqn", "agent_1": "ppo"}, first_episode=1)
    second.reset()
    second.step(
        {"agent_0": 1.0, "agent_1": 0.4},
        {"agent_0": True, "agent_1": True},
        {"agent_0": False, "agent_1": False},
        {"agent_0": _info(30, True), "agent_1": _info(22, True)},
    )
    frame = pd.DataFrame([r.__dict__ for r in [a0, a1, *second.records]])
    summary = summarize_episodes(frame)
    # joint score: mean over agents per episode, then over episodes: ((2.1 + 0) / 2 + (1.0 + 0.4) / 2) / 2
    assert summary["joint"]["score"] == pytest.approx(0.875)
    assert summary["joint"]["crash_rate"] == pytest.approx(0.75)
    assert summary["joint"]["spawn_crash_rate"] == pytest.approx(0.25)
    assert summary["agent_0"]["score"] == pytest.approx(1.55) and summary["agent_1"]["algo"] == "ppo"
    assert summary["agent_0"]["avg_reward"] == pytest.approx((0.7 + 1.0) / 2)
    assert summary["joint"]["episodes"] == 2


def test_evaluation_seeds_are_held_out_and_paired():
    assert evaluation_seeds(0, 3) == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1, EVAL_SEED_BASE + 2]
    assert set(evaluation_seeds(0, 100)).isdisjoint(evaluation_seeds(1, 100))
    with pytest.raises(ValueError, match="seed must be below 1000000"):
        load_experiment(base={"episodes": 1, "seed": EVAL_SEED_BASE})


@pytest.mark.parametrize(("name", "action"), [("idle", 1), ("slower", 4)])
def test_constant_baselines_send_their_action(name, action, monkeypatch):
    env = make_env(config=SMALL)
    sent = []
    original = env.step
    monkeypatch.setattr(env, "step", lambda actions: sent.append(dict(actions)) or original(actions))
    exp = load_experiment(base={"episodes": 1, "env": SMALL})
    from ind_sb3.evaluation.policies import BASELINES

    evaluate_policy(BASELINES[name](0), env, evaluation_seeds(0, 2))
    assert sent and all(set(step.values()) == {action} for step in sent)
    result, summary = evaluate_baseline(name, exp, episodes=2)
    assert len(result.records) == 6 and summary["joint"]["episodes"] == 2


def test_slower_brakes_and_idle_keeps_speed():
    exp = load_experiment(base={"episodes": 1, "env": {**SMALL, "vehicles_density": 1}})
    _, slower = evaluate_baseline("slower", exp, episodes=2)
    _, idle = evaluate_baseline("idle", exp, episodes=2)
    assert slower["joint"]["mean_speed"] < idle["joint"]["mean_speed"] - 1


def test_random_baseline_is_seeded():
    env = make_env(config=SMALL)
    runs = [evaluate_policy(RandomPolicy(5), env, evaluation_seeds(0, 2)).frame() for _ in range(2)]
    pd.testing.assert_frame_equal(*runs)
    other = evaluate_policy(RandomPolicy(6), env, evaluation_seeds(0, 2)).frame()
    assert not runs[0][["score", "length"]].equals(other[["score", "length"]])


def test_idm_baseline_drives_with_highway_env_driver():
    from highway_env.vehicle.behavior import IDMVehicle

    env = make_env(config={**SMALL, "vehicles_density": 1, "duration": 8})
    env.reset(seed=EVAL_SEED_BASE)
    policy = IDMPolicy()
    policy.reset(env)
    assert all(type(v) is IDMVehicle for v in env.core.controlled_vehicles)
    assert all(v in env.core.road.vehicles for v in env.core.controlled_vehicles)
    speeds = []
    obs = {a: None for a in env.agents}
    while env.agents:
        obs, _rewards, *_ = env.step(policy.act(env, obs))
        speeds.append(np.mean([v.speed for v in env.core.controlled_vehicles]))
    assert speeds[-1] > 26  # accelerates toward the 30 m/s top speed
    # Observations and rewards follow the new vehicles.
    assert env.core.observation_type.agents_observation_types[0].observer_vehicle is env.core.controlled_vehicles[0]


def test_evaluate_run_folder_writes_rows_and_summary(tmp_path, capsys):
    args = [
        "--episodes",
        "1",
        "--out",
        str(tmp_path),
        "--set",
        "env.vehicles_count=5",
        "--set",
        "env.duration=6",
        "--no-progress",
    ]
    assert run_main(args) == 0
    (run_dir,) = tmp_path.iterdir()
    assert main([str(run_dir), "--episodes", "3"]) == 0
    out = capsys.readouterr().out
    assert "| joint |" in out and "agent_2" in out
    setting = run_dir / "eval" / "seed0__ep3"  # one folder per evaluation setting
    assert f"wrote: {setting / 'eval.csv'}" in out
    rows = pd.read_csv(setting / "eval.csv")
    assert len(rows) == 9 and set(rows["seed"]) == set(evaluation_seeds(0, 3))
    assert (setting / "eval_summary.yaml").is_file()
    first = rows.copy()
    assert main([str(run_dir), "--episodes", "3", "--force"]) == 0
    pd.testing.assert_frame_equal(first, pd.read_csv(setting / "eval.csv"))  # deterministic


def test_evaluations_keep_earlier_results(tmp_path, capsys, monkeypatch):
    assert run_main(["--episodes", "1", "--out", str(tmp_path), "--set", "env.duration=3", "--no-progress"]) == 0
    (run_dir,) = tmp_path.iterdir()
    assert main([str(run_dir), "--episodes", "2"]) == 0
    first = (run_dir / "eval" / "seed0__ep2" / "eval.csv").read_bytes()
    # Other settings get a folder of their own; the earlier results stay.
    assert main([str(run_dir), "--episodes", "1", "--seed", "1"]) == 0
    assert len(pd.read_csv(run_dir / "eval" / "seed1__ep1" / "eval.csv")) == 3
    assert (run_dir / "eval" / "seed0__ep2" / "eval.csv").read_bytes() == first
    assert not (run_dir / "eval.csv").exists()
    capsys.readouterr()

    # The same settings again: refused in one line before anything is evaluated.
    def no_evaluation(*args, **kwargs):
        raise AssertionError("evaluated although the result would be refused")

    monkeypatch.setattr("ind_sb3.evaluation.loop.evaluate_policy", no_evaluation)
    assert main([str(run_dir), "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {run_dir / 'eval' / 'seed0__ep2'} already holds an evaluation")
    assert "--force" in err and err.count("\n") == 1
    assert (run_dir / "eval" / "seed0__ep2" / "eval.csv").read_bytes() == first


def test_baseline_evaluations_keep_earlier_results(tmp_path, capsys):
    config = tmp_path / "small.yaml"
    config.write_text("name: small\nepisodes: 1\nenv:\n  vehicles_count: 5\n  duration: 3\n")
    args = ["--baseline", "idle", "--config", str(config), "--episodes", "1", "--out", str(tmp_path / "idle")]
    assert main(args) == 0
    results = tmp_path / "idle" / "eval" / "seed0__ep1"
    assert len(pd.read_csv(results / "eval.csv")) == 3 and (results / "eval_summary.yaml").is_file()
    (results / "eval.csv").write_text("an earlier result\n")
    capsys.readouterr()
    assert main(args) == 2
    assert "already holds an evaluation" in capsys.readouterr().err
    assert (results / "eval.csv").read_text() == "an earlier result\n"
    assert main([*args, "--force"]) == 0
    assert len(pd.read_csv(results / "eval.csv")) == 3


def test_video_shows_every_controlled_vehicle(tmp_path):
    import imageio.v2 as imageio

    exp = load_experiment(base={"episodes": 1, "env": {**SMALL, "duration": 2}})
    path = tmp_path / "eval.mp4"
    evaluate_baseline("idle", exp, episodes=1, video_path=path)
    reader = imageio.get_reader(path)
    frame = reader.get_data(0)
    n_frames = reader.count_frames()
    reader.close()
    assert frame.shape[0] == 3 * 150 and frame.shape[1] == 600  # one 600x150 panel per controlled vehicle
    assert n_frames >= 2 * 15  # every simulation step of a 2 s episode
    assert frame.std() > 5  # not a blank frame
    assert [p.name for p in tmp_path.iterdir()] == ["eval.mp4"]  # encoded beside it, then renamed over it


def test_a_video_that_fails_mid_encoding_leaves_no_file(tmp_path):
    pytest.importorskip("imageio")
    from ind_sb3.evaluation.video import _write_video

    frame = np.zeros((150, 600, 3), dtype=np.uint8)
    with pytest.raises(ValueError):
        _write_video([frame, frame[:, :, :2]], tmp_path / "eval.mp4", fps=15)  # a frame the encoder refuses
    assert list(tmp_path.iterdir()) == []


def test_a_video_without_xdg_runtime_dir_keeps_stderr_free_of_sdls_error_line(tmp_path):
    # SDL prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." when pygame starts without
    # one (containers, batch jobs): it read like an error of this command, which still exited 0.
    import os

    import imageio.v2 as imageio

    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump({"episodes": 1, "env": {**SMALL, "duration": 2}}))
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_RUNTIME_DIR", "SDL_VIDEODRIVER")}
    args = ["--baseline", "idle", "--config", str(config), "--episodes", "1", "--video", "--out", str(tmp_path)]
    proc = subprocess.run(
        [sys.executable, "-m", "ind_sb3.evaluate", *args], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert "XDG_RUNTIME_DIR" not in proc.stderr and "error" not in proc.stderr, proc.stderr
    reader = imageio.get_reader(tmp_path / "eval" / "seed0__ep1" / "eval.mp4")
    frame = reader.get_data(0)
    reader.close()
    assert frame.std() > 5  # rendered, not the black frames of SDL's dummy video driver


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["does/not/exist"], "run folder 'does/not/exist' does not exist"),
        (["--baseline", "expert"], "unknown baseline 'expert'; accepted: random, idle, slower, idm"),
        (["--baseline", "idle", "--episodes", "0"], "--episodes must be an integer >= 1"),
        ([], "give a run folder, or --baseline NAME"),
    ],
)
def test_cli_errors(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_foreign_folder_is_rejected_without_traceback(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    proc = subprocess.run(
        [sys.executable, "-m", "ind_sb3.evaluate", str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "is not an ind_sb3 run folder" in proc.stderr
    assert "Traceback" not in proc.stderr
    (tmp_path / "config.yaml").write_text("episodes: 1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "ind_sb3.evaluate", str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "has no saved model" in proc.stderr and "Traceback" not in proc.stderr


def test_a_run_is_evaluated_behind_test_time_shields_into_a_folder_of_their_own(tmp_path, capsys, monkeypatch):
    assert run_main(["--episodes", "1", "--out", str(tmp_path), "--set", "env.duration=3", "--no-progress"]) == 0
    (run_dir,) = tmp_path.iterdir()
    assert main([str(run_dir), "--episodes", "2"]) == 0
    plain = (run_dir / "eval" / "seed0__ep2" / "eval.csv").read_bytes()
    configs, built = [], []
    build_env = runs.build_env

    def recording(env_id, config, *args, **kwargs):
        configs.append(dict(config))
        built.append(build_env(env_id, config, *args, **kwargs))
        return built[-1]

    monkeypatch.setattr(runs, "build_env", recording)
    shields = ["--set", "env.lane_change_shield=true", "--set", "env.headway_shield=3"]
    assert main([str(run_dir), "--episodes", "2", *shields]) == 0
    (config,) = configs
    assert config["lane_change_shield"] is True and config["headway_shield"] == 3
    assert isinstance(built[0], RulesWrapper) and built[0].rules.headway.ttc == 3 and built[0].rules.lane_change
    assert "headway_shield" not in yaml.safe_load((run_dir / "config.yaml").read_text())["env"]  # the run's own
    folder = run_dir / "eval" / "seed0__ep2__headway_shield-3__lane_change_shield-true"
    assert len(pd.read_csv(folder / "eval.csv")) == 6
    summary = yaml.safe_load((folder / "eval_summary.yaml").read_text())
    assert summary["test_time_shields"] == {"lane_change_shield": True, "headway_shield": 3}
    assert (run_dir / "eval" / "seed0__ep2" / "eval.csv").read_bytes() == plain  # the plain evaluation stays
    capsys.readouterr()
    for args, message in [
        (["--set", "env.vehicles_density=2"], "evaluate --set takes the env's shield keys only, got 'env.vehicles_"),
        (["--set", "env.headway_shield_stop=true"], "headway_shield_stop needs headway_shield"),
        (["--set", "env.headway_shield=3", "--set", "env.lane_change_shield=true"], "already holds an evaluation"),
    ]:
        assert main([str(run_dir), "--episodes", "2", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert main(["--baseline", "idle", "--set", "env.headway_shield=3"]) == 2
    assert "--set is for run folders" in capsys.readouterr().err


def test_the_boards_self_driving_baselines_are_the_policies_that_drive_themselves():
    from ind_sb3.evaluation.policies import BASELINES
    from ind_sb3.results.schema import SELF_DRIVING_BASELINES

    drives = {name for name, make in BASELINES.items() if getattr(make(0), "drives_itself", False)}
    assert drives == SELF_DRIVING_BASELINES == {"idm"}
