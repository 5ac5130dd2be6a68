"""Board format versions: older boards read through the migrations, success rates derived only where exact, the
first write rewriting a board in the current format, and row identity with the config hash."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ind_sb3.evaluation.runs import evaluate_baseline
from ind_sb3.experiment import load_experiment
from ind_sb3.leaderboard import main
from ind_sb3.results.board_io import append_row, migrate_board, read_leaderboard
from ind_sb3.results.ranking import latest_runs, summarize
from ind_sb3.results.schema import (
    LEADERBOARD_COLUMNS,
    MIGRATIONS,
    SCHEMA_VERSION,
    LeaderboardError,
    required_columns,
)

from .helpers import PROJECT_ROOT, make_row


def test_the_migrations_chain_up_to_the_current_columns() -> None:
    assert [m.version for m in MIGRATIONS] == list(range(1, SCHEMA_VERSION + 1))
    assert list(MIGRATIONS[-1].columns) == LEADERBOARD_COLUMNS


def _as_v2(board: Path, target: Path, **replace: str) -> None:
    """Write ``board`` (current format) as a format-2 board: train_timesteps, no success_rate, rules, road_hash
    or schema."""
    df = pd.read_csv(board, dtype=str, keep_default_na=False)
    df = df.drop(columns=["success_rate", "rules", "road_hash", "schema"])
    df = df.rename(columns={"train_env_steps": "train_timesteps"})
    for column, value in replace.items():
        df[column] = value
    assert list(df.columns) == required_columns(2)
    target.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(target, index=False, quoting=csv.QUOTE_MINIMAL)


def test_highway_success_is_not_crashing() -> None:
    """The premise of the success rates derived for older highway rows: without offroad_terminal an agent's
    episode ends by a crash or at the time limit, so it succeeds exactly when it does not crash."""
    exp = load_experiment(PROJECT_ROOT / "experiments" / "paper.yaml", ["env.duration=8"])
    assert not exp.env.get("offroad_terminal")
    result, summary = evaluate_baseline("idle", exp, episodes=4, seed=5)
    frame = result.frame()
    assert frame["crashed"].any() and not frame["crashed"].all()  # both kinds of ending occur
    assert (frame["success"] == ~frame["crashed"].astype(bool)).all()
    assert summary["joint"]["success_rate"] == pytest.approx(1 - summary["joint"]["crash_rate"])


def test_older_rows_get_a_success_rate_only_where_their_config_is_known(tmp_path: Path) -> None:
    # A copy of the project's experiments reproduces the committed rows' config hashes: their env is known.
    shutil.copytree(PROJECT_ROOT / "experiments", tmp_path / "experiments")
    committed = read_leaderboard(PROJECT_ROOT / "leaderboards" / "light_traffic.csv")
    old = tmp_path / "leaderboards" / "light_traffic.csv"
    _as_v2(PROJECT_ROOT / "leaderboards" / "light_traffic.csv", old)
    df = read_leaderboard(old)
    assert df.attrs["schema"] == 2 and list(df.columns) == LEADERBOARD_COLUMNS
    np.testing.assert_allclose(df["success_rate"], 1 - df["crash_rate"], atol=1e-6)
    assert df["train_env_steps"].tolist() == committed["train_env_steps"].tolist()
    # The rules and the road come from the same experiments: those of the committed board.
    for column in ("rules", "road_hash"):
        assert df[column].fillna("").tolist() == committed[column].fillna("").tolist(), column
    # Without the experiment that made them (another config hash), nothing is derived.
    # (run_dir too: a row's run folder may exist on the machine that made it, and its config.yaml would say it)
    _as_v2(PROJECT_ROOT / "leaderboards" / "light_traffic.csv", old, config_hash="edited", run_dir="gone")
    assert read_leaderboard(old)["success_rate"].isna().all()
    # Nor on an env whose episodes can end otherwise: offroad_terminal.
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("env_id: highway-v0\nenv:\n  offroad_terminal: true\n")
    _as_v2(PROJECT_ROOT / "leaderboards" / "light_traffic.csv", old, run_dir=str(run))
    assert read_leaderboard(old)["success_rate"].isna().all()


def test_migrate_rewrites_an_older_board_once_and_keeps_every_value(tmp_path: Path, capsys) -> None:
    board = tmp_path / "leaderboards" / "paper.csv"
    _as_v2(PROJECT_ROOT / "leaderboards" / "paper.csv", board)
    before = read_leaderboard(board)
    assert main([str(board), "--migrate"]) == 0
    assert "rewritten from format 2" in capsys.readouterr().out
    after = read_leaderboard(board)
    assert after.attrs["schema"] == SCHEMA_VERSION and board.read_text().splitlines()[0] == ",".join(
        LEADERBOARD_COLUMNS
    )
    pd.testing.assert_frame_equal(after, before)
    text = board.read_text()
    assert migrate_board(board) == SCHEMA_VERSION and board.read_text() == text  # a current board is left alone


def test_a_board_of_a_newer_format_is_refused_in_one_line(tmp_path: Path) -> None:
    board = tmp_path / "lb.csv"
    append_row(board, make_row())
    board.write_text(board.read_text().replace(f",{SCHEMA_VERSION}\n", f",{SCHEMA_VERSION + 1}\n"))
    with pytest.raises(LeaderboardError, match="written by a newer ind_sb3"):
        read_leaderboard(board)
    with pytest.raises(ValueError, match="newer ind_sb3"):
        append_row(board, make_row(seed=1))


def test_a_current_board_without_the_schema_column_is_read(tmp_path: Path) -> None:
    board = tmp_path / "lb.csv"
    append_row(board, make_row())
    pd.read_csv(board).drop(columns=["schema"]).to_csv(board, index=False)  # e.g. saved back by pandas
    df = read_leaderboard(board)
    assert df.attrs["schema"] == SCHEMA_VERSION and df["score"].tolist() == [make_row()["score"]]


def test_two_configs_with_one_name_never_merge() -> None:
    """Same experiment, algo, seed, budget and evaluation size, other config hash: two cells, two methods."""
    rows = [make_row(seed=s, config_hash=h, score=v) for h, v in (("aaa", 10.0), ("bbb", 30.0)) for s in range(3)]
    df = pd.DataFrame(rows, columns=LEADERBOARD_COLUMNS)
    assert len(latest_runs(df)) == len(rows)
    summary = summarize(df, reps=50)
    assert sorted(zip(summary["config_hash"], summary["n_seeds"], summary["mean"], strict=True)) == [
        ("aaa", 3, 10.0),
        ("bbb", 3, 30.0),
    ]
    # A re-run of one cell (same hash) still counts once, the last one.
    rerun = pd.DataFrame([*rows, make_row(seed=0, config_hash="aaa", score=13.0)], columns=LEADERBOARD_COLUMNS)
    assert summarize(rerun, reps=50).set_index("config_hash").loc["aaa", "mean"] == pytest.approx((13 + 20) / 3)
