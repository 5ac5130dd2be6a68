"""The boards' learning targets (``ind_sb3.results.targets``): which learner row meets each, checked on boards
made here, and the generated ``<!-- board:*:targets -->`` block."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ind_sb3.leaderboard import main
from ind_sb3.results.board_io import append_row
from ind_sb3.results.targets import TARGETS, check_target

from .helpers import make_row

TARGET = {target.board: target for target in TARGETS}


def board(rows: dict[str, list[dict]], experiment: str, **common) -> pd.DataFrame:
    """A board of ``experiment``: per algo, one row per seed with the given metrics (baselines untrained)."""
    out = []
    for algo, seeds in rows.items():
        budget = {"train_budget": "none"} if algo in ("idle", "slower", "idm", "random") else {}
        for seed, metrics in enumerate(seeds):
            out.append(make_row(experiment=experiment, algo=algo, seed=seed, **{**common, **budget, **metrics}))
    return pd.DataFrame(out)


def seeds(n: int, **metrics) -> list[dict]:
    return [dict(metrics) for _ in range(n)]


def test_a_learner_with_five_seeds_meets_a_number():
    df = board({"dqn": seeds(5, score=13.0), "idm": seeds(5, score=13.3)}, "merge")
    check = check_target(TARGET["merge"], df, reps=200)
    assert check is not None and check.met and check.label == "dqn" and check.seeds == 5
    assert check.score[0] == 13.0
    fewer = board({"dqn": seeds(4, score=13.0), "idm": seeds(5, score=13.3)}, "merge")
    assert check_target(TARGET["merge"], fewer, reps=200) is None  # four seeds do not count
    low = check_target(TARGET["merge"], board({"dqn": seeds(5, score=12.0)}, "merge"), reps=200)
    assert low is not None and not low.met and low.missed == ["score >= 12.5"]


def test_rows_behind_rules_never_meet_a_target():
    df = board({"dqn": seeds(5, score=20.0, rules="lane_change"), "ppo": seeds(5, score=10.0)}, "merge")
    check = check_target(TARGET["merge"], df, reps=200)
    assert check is not None and check.label == "ppo" and not check.met


def test_baseline_conditions_read_the_same_ranking_and_the_nearest_row_is_shown():
    rows = {
        "ppo": seeds(5, score=9.0, success_rate=0.8),  # success met, score below always-SLOWER's
        "dqn": seeds(5, score=8.0, success_rate=0.5),  # both missed
        "slower": seeds(5, score=9.2, success_rate=0.0),
    }
    check = check_target(TARGET["roundabout"], board(rows, "roundabout"), reps=200)
    assert check is not None and check.label == "ppo" and check.missed == ["score > slower"]
    rows["a2c"] = seeds(5, score=9.5, success_rate=0.76)
    check = check_target(TARGET["roundabout"], board(rows, "roundabout"), reps=200)
    assert check is not None and check.met and check.label == "a2c"


def test_probability_of_improvement_and_interval_conditions():
    # Equal to always-IDLE: neither above it nor likely to beat it.
    same = {"a2c": seeds(5, score=3.4, success_rate=0.42), "idle": seeds(5, score=3.4, success_rate=0.42)}
    check = check_target(TARGET["intersection"], board(same, "intersection"), reps=200)
    assert check is not None and len(check.missed) == 3
    better = {"a2c": [{"score": 4.0 + 0.1 * s, "success_rate": 0.5} for s in range(5)], "idle": same["idle"]}
    check = check_target(TARGET["intersection"], board(better, "intersection"), reps=200)
    assert check is not None and check.met
    # Paper: 21 or more, with its interval above always-SLOWER's.
    paper = {"dqn": [{"score": 21.0 + s} for s in range(5)], "slower": [{"score": 16.0 + 3 * s} for s in range(5)]}
    check = check_target(TARGET["paper"], board(paper, "paper"), reps=200)
    assert check is not None and check.missed == ["score interval above slower's"]


def test_the_targets_block_reads_every_board_and_its_budget_siblings(tmp_path: Path):
    boards = tmp_path / "leaderboards"
    boards.mkdir()
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- board:*:targets -->\n<!-- /board -->\n")
    for row in board({"dqn": seeds(5, score=11.0), "idm": seeds(5, score=13.3)}, "merge").to_dict("records"):
        append_row(boards / "merge.csv", row)
    longer = board({"dqn": seeds(5, score=12.7)}, "merge", train_budget="1000 episodes", train_episodes=1000)
    for row in longer.to_dict("records"):
        append_row(boards / "merge__ep1000.csv", row)
    assert main(["--readme", str(readme)]) == 0
    lines = [line for line in readme.read_text().splitlines() if line.startswith("| merge")]
    assert len(lines) == 1
    cells = [cell.strip() for cell in lines[0].strip("|").split("|")]
    assert cells[:6] == ["merge", "score >= 12.5", "yes", "dqn", "1000 episodes", "5"]
    assert main(["--readme", str(readme), "--check"]) == 0
