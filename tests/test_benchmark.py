"""The benchmark runner: cells fill the leaderboard, reruns resume, bad input is reported."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pandas as pd
import pytest
import yaml

from ind_sb3.benchmark.boards import board_path, board_reason, finished_cells
from ind_sb3.benchmark.cells import Cell, cell_experiment, cell_identity
from ind_sb3.benchmark.cli import build_parser, main, plan
from ind_sb3.benchmark.row import CELL_TASK_PID, ray_scratch_dir, ray_scratch_root
from ind_sb3.results.board_io import append_row, read_leaderboard
from ind_sb3.results.schema import LEADERBOARD_COLUMNS

from .helpers import PROJECT_ROOT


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
    assert not (tmp_path / "lb" / "tiny.csv").exists()  # 2 evaluation episodes: not the experiment's own board
    board = read_leaderboard(tmp_path / "lb" / "tiny__eval2.csv")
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
    assert (learners["train_episodes"] == 2).all() and (learners["train_env_steps"] > 0).all()
    assert (board[board["algo"] != "idqn"]["train_episodes"] == 0).all()
    assert (learners["train_budget"] == "2 episodes").all()
    assert (board[board["algo"] != "idqn"]["train_budget"] == "none").all()
    assert (board["eval_episodes"] == 2).all()
    for run_dir in learners["run_dir"]:
        episodes = pd.read_csv(f"{run_dir}/episodes.csv")
        assert len(episodes) == 4  # 2 episodes x 2 agents
        # The held-out curve by default: about ten points (here every episode), 10 scenes each, at 0 too.
        curve = pd.read_csv(f"{run_dir}/evaluations.csv")
        assert sorted(curve["train_episodes"].unique()) == [0, 1, 2] and len(curve) == 3 * 10 * 2
        assert "--eval-every 1 --curve-episodes 10" in Path(run_dir, "command.txt").read_text()
    for run_dir in board.loc[board["algo"] != "idqn", "run_dir"]:
        assert not Path(run_dir, "evaluations.csv").exists()  # baselines do not train
    for run_dir, seed in zip(board["run_dir"], board["seed"], strict=True):
        assert len(pd.read_csv(f"{run_dir}/eval/seed{seed}__ep2/eval.csv")) == 4  # 2 episodes x 2 agents
    # Paired evaluation: a deterministic baseline gives the same score for the same seed on a rerun, and
    # differs between seeds (different held-out scenes).
    idle = board[board["algo"] == "idle"].set_index("seed")["score"]
    assert idle[0] != idle[1]
    out = capsys.readouterr().out
    assert "| rank | algo |" in out

    # The board's figures and tables from the cells' run folders: curves, per agent, learners over baselines.
    from ind_sb3.leaderboard import main as leaderboard_main

    assert leaderboard_main([str(tmp_path / "lb" / "tiny__eval2.csv"), "--reps", "50"]) == 0
    out = capsys.readouterr().out
    assert "| idqn (2 seeds) |" in out and "| idqn | agent_1 | 2 |" in out
    for figure in ("curves", "heldout", "agents"):
        assert (tmp_path / "lb" / f"tiny__eval2_{figure}.png").stat().st_size > 0

    assert main(args) == 0
    assert len(read_leaderboard(tmp_path / "lb" / "tiny__eval2.csv")) == 6  # nothing ran twice
    assert "6 already on the leaderboard, 0 to run" in capsys.readouterr().err

    assert main([*args[:-1], "--eval-episodes", "3", "--algos", "idle", "--seeds", "0", "--no-progress"]) == 0
    assert len(read_leaderboard(tmp_path / "lb" / "tiny__eval3.csv")) == 1  # other settings make a new cell
    assert len(read_leaderboard(tmp_path / "lb" / "tiny__eval2.csv")) == 6


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algos", "idqm"], "unknown method 'idqm' (did you mean"),
        (["--workers", "0"], "--workers must be an integer >= 1"),
        (["--seeds", "-1"], "--seeds must be integers >= 0"),
        (["--seeds", "0", "999"], "--seeds 999: a cell evaluates on its seed's scenes, and those are tuning's"),
        (["--seeds", "998"], "the held-out learning curve's (seed 998)"),
        (["--episodes", "0"], "--episodes must be an integer >= 1"),
        (["--eval-every", "-1"], "--eval-every must be an integer >= 0"),
        (["--curve-episodes", "0"], "--curve-episodes must be an integer >= 1"),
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


def _cell(config: Path, method: str = "idqn", **overrides: object) -> Cell:
    settings: dict[str, object] = {"seed": 0, "episodes": None, "timesteps": None, "eval_episodes": 100}
    settings.update(overrides)
    return Cell(str(config), "tiny", method, **settings)  # type: ignore[arg-type]


def test_board_of_a_cell_is_the_experiments_only_for_its_own_settings(tiny_experiment, tmp_path):
    lb = tmp_path / "lb"
    assert board_path(_cell(tiny_experiment), lb) == lb / "tiny.csv"
    assert board_path(_cell(tiny_experiment, episodes=2), lb) == lb / "tiny.csv"  # the YAML's own budget
    assert board_path(_cell(tiny_experiment, episodes=3), lb) == lb / "tiny__ep3.csv"
    assert board_path(_cell(tiny_experiment, timesteps=50), lb) == lb / "tiny__ts50.csv"
    assert board_path(_cell(tiny_experiment, eval_episodes=3), lb) == lb / "tiny__eval3.csv"
    assert board_path(_cell(tiny_experiment, "idle", episodes=3, eval_episodes=3), lb) == lb / "tiny__ep3__eval3.csv"
    assert board_path(_cell(tiny_experiment, episodes=3), lb, tmp_path / "mine.csv") == tmp_path / "mine.csv"


def test_a_quick_checks_board_is_git_ignored_and_the_benchmark_says_so(tiny_experiment):
    """Boards of cells evaluated on other than the default episodes stay out of git; other budgets' boards do not."""
    if shutil.which("git") is None or not (PROJECT_ROOT / ".git").exists():
        pytest.skip("needs git and the project's checkout")
    lb = PROJECT_ROOT / "leaderboards"
    quick = [_cell(tiny_experiment, eval_episodes=3), _cell(tiny_experiment, "idle", episodes=3, eval_episodes=3)]
    names = [board_path(cell, lb) for cell in quick]
    names += [names[1].with_name(names[1].name + ".lock"), names[1].with_name(names[1].stem + "_intervals.png")]
    committed = [board_path(_cell(tiny_experiment, episodes=3), lb), lb / "light_traffic__ep3000.csv"]
    committed += [lb / "merge__ep1000.csv", lb / "paper.csv"]

    def ignored(path: Path) -> bool:
        argv = ["git", "check-ignore", "-q", "--no-index", str(path.relative_to(PROJECT_ROOT))]
        return subprocess.run(argv, cwd=PROJECT_ROOT, check=False).returncode == 0

    assert [ignored(path) for path in names] == [True] * len(names)
    assert [ignored(path) for path in committed] == [False] * len(committed)
    assert "a quick check's board, git-ignored" in board_reason(quick[0], explicit=False)
    assert "git-ignored" not in board_reason(_cell(tiny_experiment, episodes=3), explicit=False)


def test_finished_cells_use_the_row_identity_with_the_budget(tiny_experiment, tmp_path):
    board = tmp_path / "board.csv"
    cell = _cell(tiny_experiment, seed=1)
    filler = dict.fromkeys(LEADERBOARD_COLUMNS, "")
    append_row(board, {**filler, **cell_identity(cell, cell_experiment(cell)), "train_episodes": 2})
    assert finished_cells([cell], tmp_path, board) == {cell}
    # The same method and seed at another budget or evaluation size is another cell.
    others = [_cell(tiny_experiment, seed=1, episodes=3), _cell(tiny_experiment, seed=1, eval_episodes=5)]
    assert finished_cells(others, tmp_path, board) == set()


def test_committed_boards_still_count_their_cells_as_finished():
    args = ["--config", str(PROJECT_ROOT / "experiments" / "paper.yaml"), "--leaderboards", "unused"]
    args += ["--algos", "random", "idle", "slower", "idm", "idqn", "ippo", "ps-dqn", "ps-ppo"]
    cells = plan(build_parser().parse_args(args))
    assert len(finished_cells(cells, PROJECT_ROOT / "leaderboards")) == len(cells) == 24
    tuned = plan(build_parser().parse_args(["--config", str(PROJECT_ROOT / "experiments/tuned/paper_dqn_ep300.yaml")]))
    tuned = [c for c in tuned if c.method == "idqn"]
    assert len(finished_cells(tuned, PROJECT_ROOT / "leaderboards")) == 3


def test_a_quick_check_does_not_land_in_the_experiments_board(tiny_experiment, tmp_path, capsys):
    lb = tmp_path / "lb"
    lb.mkdir()
    own = lb / "tiny.csv"
    own.write_text("experiment,algo\n")  # stands for the committed board: it must not even be read
    args = ["--config", str(tiny_experiment), "--algos", "idle", "idqn", "--seeds", "0", "--episodes", "1"]
    args += ["--eval-episodes", "2", "--workers", "2", "--out", str(tmp_path / "runs"), "--leaderboards", str(lb)]
    assert main([*args, "--no-progress"]) == 0
    err = capsys.readouterr().err
    quick = lb / "tiny__ep1__eval2.csv"
    assert f"rows go to {quick} (training budget 1 episode instead of the experiment's 2 episodes; " in err
    assert own.read_text() == "experiment,algo\n"
    board = read_leaderboard(quick)
    assert sorted(zip(board["algo"], board["train_budget"], strict=True)) == [("idle", "none"), ("idqn", "1 episode")]

    # Asked for explicitly, the rows go to the named board (a copy here, so its cells are finished already).
    named = tmp_path / "named.csv"
    named.write_bytes(quick.read_bytes())
    assert main([*args, "--leaderboard", str(named), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert f"rows go to {named} (named by --leaderboard)" in captured.err
    assert "2 already on the leaderboard, 0 to run" in captured.err


def test_ray_scratch_folders_are_per_user_and_per_output_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    root = ray_scratch_root(tmp_path / "runs")
    assert root == ray_scratch_root("runs")  # the resolved path: the same folder however --out is spelled
    assert root != ray_scratch_root(tmp_path / "other")
    assert root.parent.name == f"ind_sb3-ray-{os.getuid()}" and root.is_relative_to(tempfile.gettempdir())
    cell = _cell(tmp_path / "tiny.yaml", seed=1)
    assert ray_scratch_dir(cell, "runs").parent == root
    assert ray_scratch_dir(cell, "runs") != ray_scratch_dir(_cell(tmp_path / "tiny.yaml", seed=2), "runs")


def test_a_cell_task_records_its_process_id_in_its_scratch_folder_while_it_runs(tiny_experiment, tmp_path, monkeypatch):
    """``_cell_task`` called directly (no Ray): the id is there while the cell trains, the folder gone after."""
    import ind_sb3.benchmark.row as benchmark

    cell = dataclasses.replace(_cell(tiny_experiment, "idle", eval_episodes=2), config_text=tiny_experiment.read_text())
    out = tmp_path / "runs"
    seen: list[int] = []
    real = benchmark.cell_row

    def spying(cell: Cell, work: str) -> dict:
        seen.append(int((ray_scratch_dir(cell, out) / CELL_TASK_PID).read_text()))
        assert Path(work) == ray_scratch_dir(cell, out)  # no shared filesystem: the cell runs in its scratch folder
        return real(cell, work)

    monkeypatch.setattr(benchmark, "cell_row", spying)
    (row,), relative, files = benchmark._cell_task((cell, str(out), False))
    assert seen == [os.getpid()] and row["algo"] == "idle"
    assert Path(row["run_dir"]) == ray_scratch_dir(cell, out) / relative and files  # returned to the driver
    assert not ray_scratch_dir(cell, out).exists()


def test_a_learner_behind_rules_also_gets_its_rules_off_row(tmp_path, capsys):
    """A cell whose env has rules writes two rows: the learners behind the rules, and the same models evaluated with
    the rules switched off on the same scenes (the learned part alone), as ``evaluate --set env.<key>=...`` gives."""
    from ind_sb3.benchmark.cells import RULES_OFF_SUFFIX, rules_off
    from ind_sb3.evaluation.runs import evaluate_run_dir

    config = tmp_path / "ruled.yaml"
    env = {"vehicles_count": 5, "duration": 5, "controlled_vehicles": 2, "lane_change_shield": True}
    env["headway_shield"] = 3.0
    data = {"name": "ruled", "env": env, "algo": "dqn", "episodes": 2, "hyperparams": {"dqn": {"learning_starts": 5}}}
    config.write_text(yaml.safe_dump(data))
    board = tmp_path / "board.csv"
    args = ["--config", str(config), "--algos", "idqn", "idle", "--seeds", "0", "--eval-episodes", "3"]
    assert main([*args, "--out", str(tmp_path / "runs"), "--leaderboard", str(board), "--no-progress"]) == 0
    rows = read_leaderboard(board).set_index("algo")
    assert sorted(rows.index) == ["idle", "idqn", "idqn" + RULES_OFF_SUFFIX]
    assert rows.loc["idqn", "rules"] == rows.loc["idle", "rules"] == "lane_change+headway3"
    off = rows.loc["idqn" + RULES_OFF_SUFFIX]
    assert pd.isna(off["rules"]) or off["rules"] == ""
    assert off["config_hash"] == rows.loc["idqn", "config_hash"] and off["run_dir"] == rows.loc["idqn", "run_dir"]
    assert rules_off(env) == {"lane_change_shield": False, "headway_shield": 0.0}
    _, summary = evaluate_run_dir(off["run_dir"], episodes=3, seed=0, overwrite=True, shields=rules_off(env))
    assert off["score"] == round(float(summary["joint"]["score"]), 6)
    capsys.readouterr()
