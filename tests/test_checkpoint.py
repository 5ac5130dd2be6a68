"""Checkpoints and ``--resume``: a killed run continues to the same result as an uninterrupted one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import yaml

from ind_sb3.learners.algorithms import ALGORITHMS
from ind_sb3.learners.checkpoint import RESUME_HASH, latest_checkpoint, read_run_record, write_run_record
from ind_sb3.learners.training import train

from .helpers import (
    CHECKPOINT_ENV,
    CHECKPOINT_HYPERPARAMS,
    Kill,
    checkpoint_experiment,
    resumed_after_interrupt,
    same_weights,
)

EPISODE_TRAIN_FREQ = {"train_freq": [1, "episode"], "gradient_steps": -1}


@pytest.mark.parametrize(
    ("algo", "hyperparams"),
    [
        ("dqn,ppo,dqn", CHECKPOINT_HYPERPARAMS),
        ("dqn,ppo,dqn", {**CHECKPOINT_HYPERPARAMS, "dqn": {**CHECKPOINT_HYPERPARAMS["dqn"], **EPISODE_TRAIN_FREQ}}),
        ("qrdqn,ppo,qrdqn", CHECKPOINT_HYPERPARAMS),
        (
            "qrdqn,dqn,qrdqn",
            {**CHECKPOINT_HYPERPARAMS, "qrdqn": {**CHECKPOINT_HYPERPARAMS["qrdqn"], **EPISODE_TRAIN_FREQ}},
        ),
        ("a2c,trpo,recurrentppo", CHECKPOINT_HYPERPARAMS),
        ("dqn", {**CHECKPOINT_HYPERPARAMS, "dqn": {**CHECKPOINT_HYPERPARAMS["dqn"], "n_steps": 3}}),
    ],
    ids=[
        "step-train-freq",
        "episode-train-freq",
        "qrdqn-step-train-freq",
        "qrdqn-episode-train-freq",
        "a2c-trpo-recurrentppo",
        "dqn-n-step-returns",
    ],
)
def test_resumed_run_equals_uninterrupted_run(tmp_path, algo, hyperparams):
    """Interrupted after episode 4, resumed from the checkpoint at episode 3: same weights, counters, schedules."""
    torch.set_num_threads(1)
    uninterrupted = train(checkpoint_experiment(algo, hyperparams=hyperparams))
    resumed = resumed_after_interrupt(lambda: checkpoint_experiment(algo, hyperparams=hyperparams), tmp_path)

    assert resumed.progress.episodes == uninterrupted.progress.episodes == 8
    assert resumed.progress.env_steps == uninterrupted.progress.env_steps
    for agent, model in uninterrupted.models.items():
        other = resumed.models[agent]
        assert type(other) is type(model)
        assert other.num_timesteps == model.num_timesteps
        assert other._n_updates == model._n_updates > 0
        assert other._current_progress_remaining == model._current_progress_remaining
        assert getattr(other, "exploration_rate", None) == getattr(model, "exploration_rate", None)
        assert same_weights(other, model), agent
    tail = [r.__dict__ for r in uninterrupted.records if r.episode >= 3]
    assert [r.__dict__ for r in resumed.records] == tail


@pytest.mark.parametrize("algo", ["dqn", "ppo", "qrdqn", "a2c", "recurrentppo"])
def test_a_resumed_parameter_sharing_run_equals_the_uninterrupted_one(tmp_path, algo):
    """One model for all agents on SuperSuit's VecEnv: interrupted after episode 4, resumed from the checkpoint at
    episode 3 (inside DQN's train_freq phase, inside a partly filled rollout), it ends with the same weights,
    counters, buffers and episodes."""
    torch.set_num_threads(1)
    uninterrupted = train(checkpoint_experiment(algo), shared=True)
    resumed = resumed_after_interrupt(lambda: checkpoint_experiment(algo), tmp_path, shared=True)

    assert resumed.progress.episodes == uninterrupted.progress.episodes == 8
    assert resumed.progress.env_steps == uninterrupted.progress.env_steps
    assert resumed.progress.agent_steps == uninterrupted.progress.agent_steps
    model, other = uninterrupted.models["agent_0"], resumed.models["agent_0"]
    assert all(m is other for m in resumed.models.values())
    assert other.num_timesteps == model.num_timesteps
    assert other._n_updates == model._n_updates > 0
    assert getattr(other, "exploration_rate", None) == getattr(model, "exploration_rate", None)
    assert same_weights(other, model)
    if hasattr(model, "replay_buffer"):
        assert other.replay_buffer.pos == model.replay_buffer.pos
        assert np.array_equal(other.replay_buffer.rewards, model.replay_buffer.rewards)
    tail = [r.__dict__ for r in uninterrupted.records if r.episode >= 3]
    assert [r.__dict__ for r in resumed.records] == tail


def test_a_recurrent_rollout_resumed_from_a_checkpoint_keeps_its_lstm_states(tmp_path):
    """RecurrentPPO checkpointed inside its last rollout: the resumed rollout buffer holds the uninterrupted one's
    observations and LSTM states (loading a model zeroes its LSTM states; the checkpoint restores them)."""
    torch.set_num_threads(1)
    hyperparams = {"recurrentppo": {**CHECKPOINT_HYPERPARAMS["recurrentppo"], "n_steps": 24}}
    uninterrupted = train(checkpoint_experiment("recurrentppo", hyperparams=hyperparams))

    def stop_after_seven(records, progress):
        if progress.episodes == 7:
            raise Kill

    train(
        checkpoint_experiment("recurrentppo", hyperparams=hyperparams),
        on_episode=stop_after_seven,
        checkpoint_dir=tmp_path,
        checkpoint_every=6,
    )
    checkpoint = latest_checkpoint(tmp_path)
    assert checkpoint is not None and checkpoint.name == "episode_000006"
    at_checkpoint = yaml.safe_load((checkpoint / "manifest.yaml").read_text())["agent_timesteps"]
    resumed = train(checkpoint_experiment("recurrentppo", hyperparams=hyperparams), resume_from=checkpoint)
    for agent, model in uninterrupted.models.items():
        buffer, other = model.rollout_buffer, resumed.models[agent].rollout_buffer
        filled = buffer.pos
        # The checkpoint fell inside the last rollout, after its first step: the states it restored are in it.
        assert model.num_timesteps - filled < at_checkpoint[agent] < model.num_timesteps
        assert other.pos == filled and model._n_updates > 0
        for name in ("observations", "episode_starts", "hidden_states_pi", "cell_states_pi", "hidden_states_vf"):
            assert np.array_equal(getattr(buffer, name)[:filled], getattr(other, name)[:filled]), (agent, name)
        assert np.abs(buffer.hidden_states_pi[:filled]).sum() > 0  # the LSTM states are not all zeros
        assert same_weights(resumed.models[agent], model)


def test_checkpoints_do_not_change_the_run(tmp_path):
    plain = train(checkpoint_experiment(episodes=5))
    checkpointed = train(checkpoint_experiment(episodes=5), checkpoint_dir=tmp_path, checkpoint_every=1)
    for agent in plain.models:
        assert same_weights(plain.models[agent], checkpointed.models[agent])
    # Only the latest is kept, and it is complete.
    names = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    assert names == ["episode_000004", "latest", "run.yaml"] or names == ["episode_000004", "latest"]
    manifest = yaml.safe_load((tmp_path / "checkpoints" / "episode_000004" / "manifest.yaml").read_text())
    assert manifest["episodes"] == 4
    assert set(manifest["agent_timesteps"]) == {"agent_0", "agent_1", "agent_2"}
    assert sorted(p.name for p in (tmp_path / "checkpoints" / "episode_000004" / "replay").iterdir()) == [
        "agent_0.pkl",
        "agent_2.pkl",
    ]


def test_a_run_record_of_an_older_run_folder_is_read_with_its_resume_hash(tmp_path):
    """Run folders written before the resume hash had its own name keep it under config_hash; both read the same."""
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "run.yaml").write_text("format: 1\nconfig_hash: abc\neval_every: 3\n")
    assert read_run_record(tmp_path) == {"format": 1, RESUME_HASH: "abc", "eval_every": 3}
    write_run_record(tmp_path, "def", {"eval_every": 4})
    assert read_run_record(tmp_path)[RESUME_HASH] == "def"


# ---- the command line, in real subprocesses ------------------------------------------------------------------

CONFIG = {
    "name": "ck",
    "env_id": "highway-v0",
    "env": CHECKPOINT_ENV,
    "algo": "dqn,ppo,dqn",
    "episodes": 10,
    "seed": 5,
    "hyperparams": CHECKPOINT_HYPERPARAMS,
}


def _config(tmp_path: Path, algo: str = CONFIG["algo"]) -> Path:
    path = tmp_path / "ck.yaml"
    path.write_text(yaml.safe_dump({**CONFIG, "algo": algo}))
    return path


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ind_sb3.run", *args, "--no-progress"],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )


def _start(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.run", *args, "--no-progress"],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _only_run_folder(out: Path) -> Path:
    folders = [p for p in out.iterdir() if p.is_dir()]
    assert len(folders) == 1, folders
    return folders[0]


def _wait_for_checkpoint(out: Path, process: subprocess.Popen, at_least: int, timeout: float = 300) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, f"the run ended before its checkpoint: {process.stderr.read()}"
        for folder in out.glob("*"):
            checkpoint = latest_checkpoint(folder)
            if checkpoint is not None and int(checkpoint.name.split("_")[1]) >= at_least:
                return folder
        time.sleep(0.05)
    raise AssertionError("no checkpoint appeared")


def _model_weights(run_dir: Path, name: str) -> dict:
    """The saved weights of an agent's model, or of the shared model (``name`` ``shared``)."""
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    algo = {spec["agent"]: spec["algo"] for spec in config["agents"]}.get(name, config["algo"][0])
    model = ALGORITHMS[algo].sb3_class.load(run_dir / "models" / f"{name}.zip", device="cpu")
    return model.policy.state_dict()


# QR-DQN's, A2C's, TRPO's and RecurrentPPO's in-process resumes are checked above; their command-line round trips
# take as long as DQN's (minutes). ps-dqn is one DQN shared by the agents (--shared).
@pytest.mark.parametrize(
    "algo",
    [
        "dqn,ppo,dqn",
        "ps-dqn",
        pytest.param("qrdqn,ppo,qrdqn", marks=pytest.mark.slow),
        pytest.param("a2c,trpo,recurrentppo", marks=pytest.mark.slow),
    ],
)
@pytest.mark.expensive  # real runs in subprocesses; the in-process resume above is the fast check
def test_kill9_after_a_checkpoint_then_resume_gives_the_uninterrupted_run(tmp_path, algo):
    shared = algo.startswith("ps-")
    config = _config(tmp_path, algo.removeprefix("ps-"))
    flags = ("--shared",) if shared else ()
    reference = _run(
        "--config", str(config), *flags, "--out", str(tmp_path / "reference"), "--checkpoint-every", "0", cwd=tmp_path
    )
    assert reference.returncode == 0, reference.stderr
    reference_dir = _only_run_folder(tmp_path / "reference")
    assert not (reference_dir / "checkpoints" / "latest").exists()  # --checkpoint-every 0 writes none

    out = tmp_path / "killed"
    process = _start("--config", str(config), *flags, "--out", str(out), "--checkpoint-every", "4", cwd=tmp_path)
    run_dir = _wait_for_checkpoint(out, process, at_least=4)
    time.sleep(0.3)  # let it write some rows past the checkpoint, which the resume must drop
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert not list((run_dir / "models").glob("*.zip"))  # killed: no final models, no summary
    assert not (run_dir / "summary.yaml").exists()

    resumed = _run("--resume", str(run_dir), cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming from" in resumed.stderr

    episodes = pd.read_csv(run_dir / "episodes.csv")
    assert len(episodes) == 10 * 3
    assert not episodes.duplicated(["episode", "agent"]).any()
    # The resumed run is the uninterrupted one: same rows, same final weights.
    pd.testing.assert_frame_equal(episodes, pd.read_csv(reference_dir / "episodes.csv"))
    for name in ("shared",) if shared else ("agent_0", "agent_1", "agent_2"):
        ours, theirs = _model_weights(run_dir, name), _model_weights(reference_dir, name)
        assert all(torch.equal(ours[k], theirs[k]) for k in theirs), name
    summary = yaml.safe_load((run_dir / "summary.yaml").read_text())
    reference_summary = yaml.safe_load((reference_dir / "summary.yaml").read_text())
    assert summary["episodes"] == 10 and summary["interrupted"] is False
    assert summary["agent_timesteps"] == reference_summary["agent_timesteps"]
    assert summary["resumed_from_episode"] >= 4
    assert (run_dir / "learning_curve.png").exists()

    again = _run("--resume", str(run_dir), cwd=tmp_path)
    assert again.returncode == 2 and "finished" in again.stderr and "Traceback" not in again.stderr


KILL_DURING_WRITE = """
import os, signal, sys
import ind_sb3.results.atomic as atomic  # the one module that renames a written file or folder into place
real_rename = os.rename
def rename(src, dst):
    if str(dst).endswith("episode_000004"):
        os.kill(os.getpid(), signal.SIGKILL)  # the checkpoint's files are written, the rename never happens
    real_rename(src, dst)
atomic.os.rename = rename
from ind_sb3.run import main
sys.exit(main(sys.argv[1:]))
"""


KILL_ARGS = ("--checkpoint-every", "2", "--no-progress")


@pytest.mark.expensive
def test_kill_during_a_checkpoint_write_keeps_the_previous_one(tmp_path):
    config = _config(tmp_path)
    out = tmp_path / "runs"
    killed = subprocess.run(
        [sys.executable, "-c", KILL_DURING_WRITE, "--config", str(config), "--out", str(out), *KILL_ARGS],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert killed.returncode == -signal.SIGKILL
    run_dir = _only_run_folder(out)
    checkpoint = latest_checkpoint(run_dir)
    assert checkpoint is not None and checkpoint.name == "episode_000002"
    assert list((run_dir / "checkpoints").glob(".episode_000004.tmp*"))  # the torn write is left aside

    resumed = _run("--resume", str(run_dir), cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    episodes = pd.read_csv(run_dir / "episodes.csv")
    assert sorted(episodes["episode"].unique()) == list(range(10))
    assert not episodes.duplicated(["episode", "agent"]).any()
    assert not list((run_dir / "checkpoints").glob(".*tmp*"))  # cleaned by the next checkpoint


@pytest.mark.expensive
def test_resume_without_any_checkpoint_restarts_in_the_same_folder(tmp_path):
    config = _config(tmp_path)
    out = tmp_path / "runs"
    process = _start("--config", str(config), "--out", str(out), "--checkpoint-every", "100", cwd=tmp_path)
    deadline = time.monotonic() + 300
    run_dir = None
    while time.monotonic() < deadline:
        found = [p for p in out.glob("*") if (p / "episodes.csv").exists() and (p / "episodes.csv").stat().st_size]
        if found:
            run_dir = found[0]
            break
        time.sleep(0.05)
    assert run_dir is not None
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    resumed = _run("--resume", str(run_dir), cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "restarts from episode 0" in resumed.stderr
    episodes = pd.read_csv(run_dir / "episodes.csv")
    assert len(episodes) == 10 * 3 and not episodes.duplicated(["episode", "agent"]).any()


def test_resume_refusals_are_one_line(tmp_path):
    config = _config(tmp_path)
    not_a_run = tmp_path / "empty"
    not_a_run.mkdir()
    result = _run("--resume", str(not_a_run), cwd=tmp_path)
    assert result.returncode == 2 and "not a run folder" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1

    result = _run("--resume", str(not_a_run), "--episodes", "3", cwd=tmp_path)
    assert result.returncode == 2 and "drop --episodes" in result.stderr

    result = _run("--config", str(config), "--checkpoint-every", "-1", cwd=tmp_path)
    assert result.returncode == 2 and "--checkpoint-every" in result.stderr


@pytest.mark.expensive
def test_resume_of_a_killed_run_whose_config_was_edited_is_refused_in_one_line(tmp_path):
    config = _config(tmp_path)
    out = tmp_path / "runs"
    process = _start("--config", str(config), "--out", str(out), "--checkpoint-every", "2", cwd=tmp_path)
    run_dir = _wait_for_checkpoint(out, process, at_least=2)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    saved["env"]["vehicles_density"] = 3
    (run_dir / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    result = _run("--resume", str(run_dir), cwd=tmp_path)
    assert result.returncode == 2 and "edited" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.expensive
def test_a_killed_benchmark_cell_resumes_from_its_checkpoint(tmp_path):
    config = tmp_path / "ck.yaml"
    config.write_text(yaml.safe_dump({**CONFIG, "algo": "dqn", "episodes": 8}))
    args = [sys.executable, "-m", "ind_sb3.benchmark", "--config", str(config), "--algos", "idqn", "--seeds", "0"]
    args += ["--eval-episodes", "2", "--workers", "1", "--out", str(tmp_path / "runs")]
    args += ["--leaderboard", str(tmp_path / "lb" / "ck.csv"), "--no-progress"]
    # Its own session, so that the kill takes the worker process too, as a crash of the machine would.
    process = subprocess.Popen(
        args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    cells = tmp_path / "runs" / "ck"
    deadline = time.monotonic() + 300
    run_dir = None
    while run_dir is None and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read()
        run_dir = (
            next((p for p in cells.glob("*") if latest_checkpoint(p) is not None), None) if cells.exists() else None
        )
        time.sleep(0.05)
    assert run_dir is not None
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    time.sleep(0.5)  # the worker process dies with its session
    assert not (tmp_path / "lb" / "ck.csv").exists()

    rerun = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    board = pd.read_csv(tmp_path / "lb" / "ck.csv")
    assert len(board) == 1 and board["train_episodes"].iloc[0] == 8
    assert board["run_dir"].iloc[0] == str(run_dir)  # the same folder, continued
    summary = yaml.safe_load((run_dir / "summary.yaml").read_text())
    assert summary["resumed_from_episode"] >= 1
    episodes = pd.read_csv(run_dir / "episodes.csv")
    assert len(episodes) == 8 * 3 and not episodes.duplicated(["episode", "agent"]).any()


def test_an_n_step_dqn_loads_with_its_n_step_buffer_and_no_warning(tmp_path):
    """SB3 warns on loading a DQN saved with n_steps > 1 that n_steps "is ignored"; the saved buffer kwargs keep
    it, so the registry's load silences that one warning and the model keeps its n-step returns."""
    from stable_baselines3.common.buffers import NStepReplayBuffer

    from ind_sb3.learners.algorithms import ALGORITHMS

    hyperparams = {"dqn": {**CHECKPOINT_HYPERPARAMS["dqn"], "n_steps": 3}}
    model = train(checkpoint_experiment("dqn", episodes=2, hyperparams=hyperparams)).models["agent_0"]
    model.save(tmp_path / "model.zip")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = ALGORITHMS["dqn"].load(tmp_path / "model.zip", device="cpu")
    assert not [w for w in caught if "is ignored" in str(w.message)]
    assert loaded.n_steps == 3 and loaded.replay_buffer_class is NStepReplayBuffer
    assert loaded.replay_buffer_kwargs["n_steps"] == 3 and loaded.replay_buffer_kwargs["gamma"] == loaded.gamma
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        type(model).load(tmp_path / "model.zip", device="cpu")
    assert [w for w in caught if "is ignored" in str(w.message)]  # the library's own load still warns
