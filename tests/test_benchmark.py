"""The benchmark runner: cells fill the leaderboard, reruns resume, bad input is reported."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml

from ind_sb3.benchmark import main
from ind_sb3.leaderboard import read_leaderboard


@pytest.fixture
def tiny_experiment(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "tiny",
                "env": {"vehicles_count": 5, "duration": 5, "controlled_vehicles": 2},
                "algo": "dqn",
                "episodes": 2,
                "hyperparams": {"dqn": {"learning_starts": 5}},
            }
        )
    )
    return path


def test_cells_fill_the_leaderboard_and_rerun_resumes(tiny_experiment, tmp_path, capsys):
    args = [
        "--config",
        str(tiny_experiment),
        "--algos",
        "idqn",
        "idle",
        "idm",
        "--seeds",
        "0",
        "1",
        "--eval-episodes",
        "2",
        "--workers",
        "2",
        "--out",
        str(tmp_path / "runs"),
        "--leaderboards",
        str(tmp_path / "lb"),
        "--no-progress",
    ]
    assert main(args) == 0
    board = read_leaderboard(tmp_path / "lb" / "tiny.csv")
    assert len(board) == 6
    assert sorted(zip(board["algo"], board["seed"], strict=True)) == [
        ("idle", 0),
        ("idle", 1),
        ("idm", 0),
        ("idm", 1),
        ("idqn", 0),
        ("idqn", 1),
    ]
    learners = board[board["algo"] == "idqn"]
    assert (learners["train_episodes"] == 2).all() and (learners["train_timesteps"] > 0).all()
    assert (board[board["algo"] != "idqn"]["train_episodes"] == 0).all()
    assert (board["eval_episodes"] == 2).all()
    for run_dir in learners["run_dir"]:
        episodes = pd.read_csv(f"{run_dir}/episodes.csv")
        assert len(episodes) == 4  # 2 episodes x 2 agents
    # Paired evaluation: a deterministic baseline gives the same score for the same seed on a rerun, and
    # differs between seeds (different held-out scenes).
    idle = board[board["algo"] == "idle"].set_index("seed")["score"]
    assert idle[0] != idle[1]
    out = capsys.readouterr().out
    assert "| rank | algo |" in out

    assert main(args) == 0
    assert len(read_leaderboard(tmp_path / "lb" / "tiny.csv")) == 6  # nothing ran twice
    assert "6 already on the leaderboard, 0 to run" in capsys.readouterr().err

    assert main([*args[:-1], "--eval-episodes", "3", "--algos", "idle", "--seeds", "0", "--no-progress"]) == 0
    assert len(read_leaderboard(tmp_path / "lb" / "tiny.csv")) == 7  # other settings make a new cell


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algos", "idqm"], "unknown method 'idqm' (did you mean"),
        (["--workers", "0"], "--workers must be an integer >= 1"),
        (["--seeds", "-1"], "--seeds must be integers >= 0"),
        (["--episodes", "0"], "--episodes must be an integer >= 1"),
    ],
)
def test_bad_input(extra, message, tiny_experiment, tmp_path, capsys):
    args = ["--config", str(tiny_experiment), "--leaderboards", str(tmp_path / "lb"), *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error: ") and err.count("\n") == 1


def test_missing_config(tmp_path, capsys):
    assert main(["--config", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read config file" in capsys.readouterr().err
