"""Boards as marl-eval's raw data: structure, values equal to the boards', curves from run folders."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from ind_sb3.export import main
from ind_sb3.leaderboard import main as leaderboard_main
from ind_sb3.results.board_io import read_leaderboard

from .helpers import PROJECT_ROOT, tiny_board


def test_a_committed_board_exports_runs_whose_means_are_the_boards(tmp_path, capsys):
    board = PROJECT_ROOT / "leaderboards" / "paper.csv"
    out = tmp_path / "paper.json"
    assert main([str(board), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    tasks = data["highway-env"]
    rows = read_leaderboard(board)
    assert set(tasks) == set(rows["experiment"])
    hybrid = rows[(rows["algo"] == "idqn-tuned-ttc-shields-stop")]
    runs = tasks["paper"][f"idqn-tuned-ttc-shields-stop+rules:{hybrid['rules'].iloc[0]}"]
    assert sorted(runs) == sorted(f"run_{s}" for s in hybrid["seed"])
    for _, row in hybrid.iterrows():
        absolute = runs[f"run_{row['seed']}"]["absolute_metrics"]
        assert np.mean(absolute["episode_return"]) == pytest.approx(row["score"])
        assert np.mean(absolute["crash_rate"]) == pytest.approx(row["crash_rate"])
    assert "idm" in tasks["paper"] and "idle+rules:lane_change+headway3" in tasks["paper"]
    assert main([str(board), "--out", str(out)]) == 2 and "--force" in capsys.readouterr().err


def test_runs_with_folders_give_their_curve_and_every_episode(tmp_path):
    board = tiny_board(tmp_path, seeds=(0,))
    frame = pd.read_csv(board)
    run = frame["run_dir"].iloc[0]
    # a held-out curve of two evaluations, written as the training's heldout module writes it
    evaluations = pd.read_csv(f"{run}/eval/seed0__ep2/eval.csv").assign(train_episodes=1)
    pd.concat([evaluations.assign(train_episodes=0), evaluations]).to_csv(f"{run}/evaluations.csv", index=False)
    out = tmp_path / "tiny.json"
    assert main([str(board), "--out", str(out)]) == 0
    (algorithm,) = json.loads(out.read_text())["highway-env"]["tiny"].values()
    steps = algorithm["run_0"]
    assert [steps["step_0"]["step_count"], steps["step_1"]["step_count"]] == [0, 1]
    assert len(steps["absolute_metrics"]["episode_return"]) == 2
    assert np.mean(steps["absolute_metrics"]["episode_return"]) == pytest.approx(frame["score"].iloc[0])


def test_the_leaderboard_command_exports_the_same_json_and_refuses_what_it_cannot_write(tmp_path, capsys):
    board = PROJECT_ROOT / "leaderboards" / "merge.csv"
    by_export, by_leaderboard = tmp_path / "a.json", tmp_path / "b.json"
    assert main([str(board), "--out", str(by_export)]) == 0
    assert leaderboard_main([str(board), "--export", "marl-eval", str(by_leaderboard)]) == 0
    assert json.loads(by_leaderboard.read_text()) == json.loads(by_export.read_text())
    capsys.readouterr()
    assert leaderboard_main([str(board), "--export", "marl-eval", str(by_leaderboard)]) == 2
    assert "--force" in capsys.readouterr().err
    assert leaderboard_main([str(board), "--export", "marl-eval", str(by_leaderboard), "--force"]) == 0
    assert leaderboard_main([str(board), "--export", "csv", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "unknown export format 'csv'; accepted: marl-eval" in err and "Traceback" not in err
    assert not (tmp_path / "c.json").exists()
