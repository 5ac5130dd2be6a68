"""Ctrl-C during the final save: the models and summary are always written whole, the curve is skipped or finished,
and no traceback reaches the terminal."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml
from stable_baselines3 import DQN

from ind_sb3.learners.coordinator import Progress
from ind_sb3.learners.training import TrainResult
from ind_sb3.results.metrics import EpisodeRecord
from ind_sb3.results.run_folder import RunFolder

from .helpers import start_run_until_episodes

TINY = ["--set", "env.vehicles_count=5", "--set", "env.duration=6", "--set", "dqn.learning_starts=10", "--no-progress"]


class FakeModel:
    num_timesteps = 7

    def save(self, path: Any) -> None:
        Path(path).write_bytes(b"model")


def _result() -> TrainResult:
    records = [
        EpisodeRecord(
            episode=e,
            agent=f"agent_{i}",
            algo="dqn",
            score=1.0 + e,
            length=5,
            crashed=False,
            spawn_crash=False,
            truncated=True,
            mean_speed=20.0,
            distance=100.0,
            right_lane_share=0.5,
        )
        for e in range(3)
        for i in range(2)
    ]
    return TrainResult(
        models={"agent_0": FakeModel(), "agent_1": FakeModel()}, progress=Progress(episodes=3), records=records
    )


def _files(folder: RunFolder) -> list[str]:
    return sorted(str(p.relative_to(folder.path)) for p in folder.path.rglob("*") if p.is_file())


def test_ctrl_c_while_the_curve_is_drawn_keeps_models_and_summary(tmp_path, monkeypatch, capsys):
    import ind_sb3.results.learning_curve

    def interrupted_plot(episodes: pd.DataFrame, path: Path, title: str) -> Path:
        Path(path).write_bytes(b"half a png")
        raise KeyboardInterrupt

    monkeypatch.setattr(ind_sb3.results.learning_curve, "plot_learning_curve", interrupted_plot)
    folder = RunFolder(tmp_path, "run")
    written = folder.write_results(_result(), 1.0, "title")
    assert [p.name for p in written] == ["agent_0.zip", "agent_1.zip"]
    assert _files(folder) == ["models/agent_0.zip", "models/agent_1.zip", "summary.yaml"]  # no partial curve
    assert yaml.safe_load((folder.path / "summary.yaml").read_text())["episodes"] == 3
    assert folder.save_interrupted
    assert "learning curve skipped" in capsys.readouterr().err


def test_ctrl_c_while_the_models_are_saved_waits_for_models_and_summary(tmp_path, monkeypatch, capsys):
    folder = RunFolder(tmp_path, "run")
    real_save = folder.save_model
    handler_before = signal.getsignal(signal.SIGINT)

    def save_then_ctrl_c(agent: str, model: Any) -> Path:
        os.kill(os.getpid(), signal.SIGINT)  # delivered while the save runs
        time.sleep(0.05)
        return real_save(agent, model)

    monkeypatch.setattr(folder, "save_model", save_then_ctrl_c)
    written = folder.write_results(_result(), 1.0, "title")  # no KeyboardInterrupt escapes
    assert [p.name for p in written] == ["agent_0.zip", "agent_1.zip"]
    assert _files(folder) == ["models/agent_0.zip", "models/agent_1.zip", "summary.yaml"]
    assert folder.save_interrupted
    err = capsys.readouterr().err
    assert err.count("finishing the models and summary.yaml first") == 1 and "learning curve skipped" in err
    assert signal.getsignal(signal.SIGINT) is handler_before


def test_without_ctrl_c_the_curve_is_written(tmp_path):
    folder = RunFolder(tmp_path, "run")
    written = folder.write_results(_result(), 1.0, "title")
    assert [p.name for p in written] == ["agent_0.zip", "agent_1.zip", "learning_curve.png"]
    assert _files(folder) == ["learning_curve.png", "models/agent_0.zip", "models/agent_1.zip", "summary.yaml"]
    assert not folder.save_interrupted


@pytest.mark.parametrize("presses", [2, 30])
def test_repeated_ctrl_c_lets_the_run_finish_its_save(tmp_path, presses):
    """The first SIGINT stops training; the later ones (every 50 ms until summary.yaml exists) cut nothing in half.

    A press while the models and summary are written skips the learning curve; one while the curve is drawn is
    ignored.
    """
    out = tmp_path / "runs"
    proc, episodes = start_run_until_episodes(out, TINY)
    folder = episodes.parent
    sent = 0
    while sent < presses and proc.poll() is None and not (folder / "summary.yaml").exists():
        proc.send_signal(signal.SIGINT)
        sent += 1
        time.sleep(0.05)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    if sent >= 2:
        assert "Ctrl-C again: still saving" in stderr or "finishing the models and summary.yaml first" in stderr
    summary = yaml.safe_load((folder / "summary.yaml").read_text())
    assert summary["interrupted"] is True
    assert (folder / "learning_curve.png").is_file() or "learning curve skipped" in stderr
    assert len(pd.read_csv(episodes)) == 3 * summary["episodes"]
    for i in range(3):
        assert DQN.load(folder / "models" / f"agent_{i}.zip", device="cpu").num_timesteps > 0
    assert not list(folder.rglob(".*tmp*"))
