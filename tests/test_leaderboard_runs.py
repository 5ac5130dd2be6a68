"""The leaderboard's figures and tables from run folders: held-out curves, per-agent results, and what it skips."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ind_sb3.config import evaluation_seeds
from ind_sb3.leaderboard import main
from ind_sb3.results.board_io import append_row, read_leaderboard
from ind_sb3.results.markdown import improvement_markdown
from ind_sb3.results.metrics import EVALUATION_COLUMNS
from ind_sb3.results.ranking import improvement
from ind_sb3.results.run_results import (
    agent_results,
    agents_markdown,
    find_heldout_curves,
    heldout_curve_points,
    run_heldout_curve,
)
from ind_sb3.results.schema import LeaderboardError

from .helpers import assert_png, make_row

AGENTS = ("agent_0", "agent_1")


def _record(episode: int, agent: str, score: float, crashed: bool, seed: int = 0) -> dict[str, Any]:
    return {
        "episode": episode,
        "agent": agent,
        "algo": "dqn",
        "score": score,
        "length": 10,
        "crashed": crashed,
        "spawn_crash": False,
        "truncated": not crashed,
        "mean_speed": 25.0,
        "distance": 250.0,
        "right_lane_share": 0.5,
        "seed": seed,
    }


def _write_curve(run_dir: Path, level: float, points: tuple[int, ...] = (0, 10, 20), scenes: int = 2) -> None:
    """A learning curve: at point p, agent_0 scores level * p / 20 + scene, agent_1 one more; agent_0 crashes."""
    rows = [
        {"train_episodes": point, **_record(scene, agent, level * point / 20 + scene + i, agent == "agent_0")}
        for point in points
        for scene in range(scenes)
        for i, agent in enumerate(AGENTS)
    ]
    run_dir.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows, columns=list(EVALUATION_COLUMNS)).to_csv(run_dir / "evaluations.csv", index=False)


def _write_eval(run_dir: Path, seed: int, scores: tuple[float, float], episodes: int = 2, legacy: bool = False) -> None:
    """A final evaluation: agent i scores scores[i] in every episode; agent_0 crashes in the first episode."""
    folder = run_dir if legacy else run_dir / "eval" / f"seed{seed}__ep{episodes}"
    folder.mkdir(parents=True, exist_ok=True)
    scenes = evaluation_seeds(seed, episodes)
    rows = [
        _record(e, agent, scores[i], agent == "agent_0" and e == 0, scenes[e])
        for e in range(episodes)
        for i, agent in enumerate(AGENTS)
    ]
    pd.DataFrame(rows).to_csv(folder / "eval.csv", index=False)


def _project(root: Path) -> Path:
    """A board: dqn and ppo (3 seeds each, 20 episodes) with curves, one dqn seed at 3 episodes, an idle baseline."""
    board = root / "leaderboards" / "synthetic.csv"
    for algo, level in (("dqn", 10.0), ("ppo", 20.0)):
        for seed in range(3):
            run_dir = f"runs/{algo}_s{seed}"
            _write_curve(root / run_dir, level + seed)
            _write_eval(root / run_dir, seed, (level + seed, level + seed + 2))
            row = make_row(algo=algo, seed=seed, score=level + seed + 1, run_dir=run_dir, eval_episodes=2)
            append_row(board, {**row, "train_budget": "20 episodes", "train_episodes": 20})
    _write_curve(root / "runs/dqn_quick", 1.0, points=(0, 3))
    append_row(
        board,
        make_row(algo="dqn", seed=0, score=1.0, run_dir="runs/dqn_quick", eval_episodes=2, train_budget="3 episodes"),
    )
    for seed in range(3):
        run_dir = f"runs/idle_s{seed}"
        _write_eval(root / run_dir, seed, (12.0, 14.0 + seed))
        baseline = make_row(algo="idle", seed=seed, score=13.0 + seed / 2, run_dir=run_dir, eval_episodes=2)
        append_row(board, {**baseline, "train_budget": "none", "train_episodes": 0, "config_hash": "env"})
    return board


def test_a_runs_curve_point_is_the_mean_over_scenes_of_the_mean_over_agents(tmp_path: Path) -> None:
    _write_curve(tmp_path, 10.0)
    curve = run_heldout_curve(tmp_path / "evaluations.csv")
    assert curve.index.tolist() == [0, 10, 20]
    # At point 10: scene 0 scores (5 + 6) / 2, scene 1 (6 + 7) / 2; agent_0 of the two agents crashes.
    assert curve.loc[10, "score"] == pytest.approx((5.5 + 6.5) / 2)
    assert curve.loc[10, "crash_rate"] == pytest.approx(0.5)
    assert curve.loc[10, "scenes"] == 2


def test_curve_points_are_the_iqm_over_seeds_at_the_points_every_run_has(tmp_path: Path) -> None:
    for seed, level in enumerate((0.0, 20.0, 40.0, 400.0)):
        _write_curve(tmp_path / f"s{seed}", level, points=(0, 10, 20) if seed else (0, 10))
    files = [tmp_path / f"s{seed}" / "evaluations.csv" for seed in range(4)]
    points = heldout_curve_points(files, reps=200)
    assert points["train_episodes"].tolist() == [0, 10]  # seed 0 has no point at 20
    # At 10 the runs score 1, 11, 21, 201 (level / 2 + 1): the IQM drops the lowest and the highest.
    at_ten = points.set_index("train_episodes").loc[10]
    assert at_ten["score"] == pytest.approx((11 + 21) / 2)
    assert at_ten["score_low"] <= at_ten["score"] <= at_ten["score_high"]
    assert at_ten["n_runs"] == 4


def test_curve_sets_never_mix_training_budgets(tmp_path: Path) -> None:
    board = read_leaderboard(_project(tmp_path))
    curve_sets, missing = find_heldout_curves(board)
    assert missing == []
    assert [(c.train_budget, list(c.methods), [len(f) for f in c.methods.values()]) for c in curve_sets] == [
        ("20 episodes", ["dqn", "ppo"], [3, 3]),
        ("3 episodes", ["dqn"], [1]),
    ]


def test_per_agent_results_per_ranking_with_intervals_from_two_seeds(tmp_path: Path) -> None:
    results = agent_results(read_leaderboard(_project(tmp_path)), reps=200)
    table = results.table
    assert results.n_found == 9 and results.missing == ["dqn seed 0 (3 episodes)"]
    full = table[table["train_budget"] == "20 episodes"].set_index(["method", "agent"])
    assert full.loc[("ppo", "agent_1"), "score"] == pytest.approx(23.0)  # seeds score 22, 23, 24: IQM = mean
    assert full.loc[("ppo", "agent_0"), "crash_rate"] == pytest.approx(0.5)
    assert full.loc[("idle", "agent_1"), "score"] == pytest.approx(15.0)
    assert full.loc[("dqn", "agent_0"), "n_seeds"] == 3
    quick = table[table["train_budget"] == "3 episodes"]
    assert set(quick["method"]) == {"idle"}  # the quick dqn run has no final evaluation here
    markdown = agents_markdown(table)
    assert "| ppo | agent_1 | 3 | 23.0 [22.0, 24.0] | 0.000 [0.000, 0.000] |" in markdown
    quick_block, full_block = markdown.split("**training budget 20 episodes, 2 evaluation episodes per run**")
    assert "**training budget 3 episodes, 2 evaluation episodes per run**" in quick_block
    assert full_block.index("| ppo | agent_0") < full_block.index("| idle | agent_0") < full_block.index("| dqn |")


def test_a_single_seed_has_no_interval(tmp_path: Path) -> None:
    _write_eval(tmp_path / "run", 0, (3.0, 4.0))
    board = tmp_path / "lb.csv"
    append_row(board, make_row(seed=0, run_dir=str(tmp_path / "run"), eval_episodes=2))
    markdown = agents_markdown(agent_results(read_leaderboard(board)).table)
    assert "| dqn | agent_0 | 1 | 3.0 | 0.500 |" in markdown


def test_an_older_run_folders_own_eval_csv_counts_only_with_the_rows_scenes(tmp_path: Path) -> None:
    _write_eval(tmp_path / "old", 0, (3.0, 4.0), legacy=True)
    board = tmp_path / "lb.csv"
    append_row(board, make_row(seed=0, run_dir=str(tmp_path / "old"), eval_episodes=2))
    assert agent_results(read_leaderboard(board)).n_found == 1
    append_row(board, make_row(seed=1, run_dir=str(tmp_path / "old"), eval_episodes=2))  # other scenes
    assert agent_results(read_leaderboard(board)).missing == ["dqn seed 1 (500 episodes)"]


def test_a_malformed_evaluations_csv_is_one_clear_error(tmp_path: Path) -> None:
    (tmp_path / "evaluations.csv").write_text("train_episodes,episode,agent\n0,0,agent_0\n")
    with pytest.raises(LeaderboardError, match="missing columns score, crashed"):
        run_heldout_curve(tmp_path / "evaluations.csv")


def test_probability_of_improvement_table_per_ranking(tmp_path: Path) -> None:
    gain = improvement(read_leaderboard(_project(tmp_path)), reps=200)
    full = gain[gain["train_budget"] == "20 episodes"].set_index("learner")
    # ppo scores 21, 22, 23 against idle's 13, 13.5, 14: every pair won. dqn's 11, 12, 13 win none but a tie.
    assert full.loc["ppo", "probability"] == 1.0 and (full.loc["ppo", "ci_low"], full.loc["ppo", "ci_high"]) == (1, 1)
    assert full.loc["dqn", "probability"] == pytest.approx(0.5 / 9)
    quick = gain[gain["train_budget"] == "3 episodes"]
    assert quick[["learner", "baseline", "n_learner", "probability"]].values.tolist() == [["dqn", "idle", 1, 0.0]]
    table = improvement_markdown(gain)
    assert "| P(learner's score > baseline's) [95% CI] | idle |" in table
    assert "| ppo (3 seeds) | 1.00 [1.00, 1.00] |" in table
    assert "| dqn (1 seed) | 0.00 [0.00, 0.00] |" in table
    lower = improvement(read_leaderboard(_project(tmp_path / "again")), "crash_rate", reps=50)
    assert (lower["probability"] == 0.5).all()  # every row's crash rate is the same: all ties
    assert "P(learner's crash_rate < baseline's)" in improvement_markdown(lower)


def test_cli_draws_the_figures_and_prints_the_tables(tmp_path: Path, capsys: Any) -> None:
    board = _project(tmp_path)
    assert main([str(board), "--reps", "100"]) == 0
    out = capsys.readouterr().out
    for name in ("synthetic_heldout.png", "synthetic_agents.png"):
        assert_png(board.parent / name)
        assert f"{board.parent / name}" in out
    assert "| ppo (3 seeds) | 1.00 [1.00, 1.00] |" in out
    assert "| ppo | agent_1 | 3 | 23.0 [" in out


def test_cli_without_run_folders_keeps_the_figures_and_still_ranks(tmp_path: Path, capsys: Any) -> None:
    """A fresh clone: the committed board, no runs/ folder, figures already committed."""
    board = _project(tmp_path / "made")
    clone = tmp_path / "clone" / "leaderboards"
    clone.mkdir(parents=True)
    (clone / "synthetic.csv").write_bytes(board.read_bytes())
    for name in ("synthetic_heldout.png", "synthetic_agents.png"):
        (clone / name).write_bytes(b"a real figure")
    assert main([str(clone / "synthetic.csv"), "--reps", "100"]) == 0
    captured = capsys.readouterr()
    assert "| rank | algo |" in captured.out and "| ppo (3 seeds) | 1.00 [1.00, 1.00] |" in captured.out
    assert "Per agent" not in captured.out
    assert "held-out learning curves not drawn: none of the 7 learner runs has its evaluations.csv" in captured.err
    assert "per-agent table and figure not drawn: none of the 10 runs" in captured.err
    for name in ("synthetic_heldout.png", "synthetic_agents.png"):
        assert (clone / name).read_bytes() == b"a real figure"


def test_cli_does_not_replace_figures_with_fewer_runs(tmp_path: Path, capsys: Any) -> None:
    board = _project(tmp_path)
    (tmp_path / "runs" / "ppo_s2" / "evaluations.csv").unlink()
    (tmp_path / "runs" / "idle_s1" / "eval" / "seed1__ep2" / "eval.csv").unlink()
    for name in ("synthetic_heldout.png", "synthetic_agents.png"):
        (board.parent / name).write_bytes(b"drawn from every run")
    assert main([str(board), "--reps", "50"]) == 0
    captured = capsys.readouterr()
    assert "1 of 7 learner runs have no evaluations.csv here (ppo seed 2 (20 episodes))" in captured.err
    assert "2 of 10 runs have no final evaluation (eval.csv) here (" in captured.err
    assert "idle seed 1" in captured.err and "dqn seed 0 (3 episodes)" in captured.err
    for name in ("synthetic_heldout.png", "synthetic_agents.png"):
        assert (board.parent / name).read_bytes() == b"drawn from every run"
    assert "| idle | agent_0 | 2 |" in captured.out  # the table shows the runs found
    assert main([str(board), "--reps", "50", "--out", str(tmp_path / "partial")]) == 0
    assert sorted(p.name for p in (tmp_path / "partial").glob("*_[ah]*.png")) == [
        "synthetic_agents.png",
        "synthetic_heldout.png",
    ]
    assert np.isfinite(agent_results(read_leaderboard(board)).table["score"]).all()


def test_the_recorded_commit_is_dirty_for_code_changes_only(tmp_path: Path) -> None:
    """A benchmark appends to the committed boards while it runs: that must not mark its later rows' code dirty."""
    import subprocess

    from ind_sb3.results.run_folder import git_commit

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True, text=True).stdout

    (tmp_path / "ind_sb3").mkdir()
    (tmp_path / "leaderboards").mkdir()
    (tmp_path / "ind_sb3" / "core.py").write_text("x = 1\n")
    (tmp_path / "leaderboards" / "board.csv").write_text("algo,score\n")
    (tmp_path / "README.md").write_text("# readme\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "start")
    head = git("rev-parse", "HEAD").strip()
    assert git_commit(tmp_path) == head
    (tmp_path / "leaderboards" / "board.csv").write_text("algo,score\nidqn,3.0\n")
    (tmp_path / "README.md").write_text("# readme, edited\n")
    (tmp_path / "ind_sb3" / "new_untracked.py").write_text("y = 2\n")
    assert git_commit(tmp_path) == head  # results, docs and untracked files: the code is the commit's
    (tmp_path / "ind_sb3" / "core.py").write_text("x = 2\n")
    assert git_commit(tmp_path) == head + "-dirty"
    assert git_commit(tmp_path.parent / "no-such-folder") == "unknown"
