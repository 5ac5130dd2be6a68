"""Tests of ind_sb3.leaderboard: concurrent-safe appends, validation, summaries, plots and the CLI."""

from __future__ import annotations

import csv
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ind_sb3.leaderboard import main
from ind_sb3.results.board_io import append_row, read_leaderboard
from ind_sb3.results.markdown import to_markdown
from ind_sb3.results.plots import plot_intervals, plot_learning_curves
from ind_sb3.results.ranking import improvement, summarize
from ind_sb3.results.schema import (
    LEADERBOARD_COLUMNS,
    LEGACY_COLUMNS,
    SCHEMA_VERSION,
    LeaderboardError,
    row_identity,
)

from .helpers import PROJECT_ROOT, assert_png, make_row


def lines_of(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def run_cli(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run ``python -m ind_sb3.leaderboard`` in a fresh interpreter, as a user would."""
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "ind_sb3.leaderboard", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


# ----------------------------------------------------------------------------------------------
# Columns and appending
# ----------------------------------------------------------------------------------------------


def test_columns_are_the_documented_fixed_order() -> None:
    assert LEADERBOARD_COLUMNS == [
        "experiment",
        "algo",
        "rules",
        "seed",
        "train_budget",
        "train_episodes",
        "train_env_steps",
        "eval_episodes",
        "score",
        "score_std",
        "avg_reward",
        "length",
        "crash_rate",
        "spawn_crash_rate",
        "success_rate",
        "mean_speed",
        "distance",
        "right_lane_share",
        "wall_time_s",
        "steps_per_s",
        "versions",
        "git_commit",
        "config_hash",
        "road_hash",
        "run_dir",
        "finished_at",
        "schema",
    ]


def test_every_evaluation_metric_is_a_ranked_leaderboard_column() -> None:
    from ind_sb3.results.metrics import METRICS
    from ind_sb3.results.schema import METRIC_COLUMNS

    assert set(METRICS) <= set(METRIC_COLUMNS) <= set(LEADERBOARD_COLUMNS)


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "er" / "lb.csv"  # parent dirs do not exist yet
    rows = [
        make_row(seed=0, score=0.1 + 0.2),  # needs full float precision to come back equal
        make_row(algo="ppo", seed=1, versions='torch=2.3, "cpu"\nbuild', score=np.float64(-3.5)),
        make_row(algo="random", seed=2, train_env_steps=None, wall_time_s=None, run_dir=None),
    ]
    for row in rows:
        append_row(path, row)
    df = read_leaderboard(path)
    assert list(df.columns) == LEADERBOARD_COLUMNS
    assert len(df) == 3
    assert df["seed"].tolist() == [0, 1, 2]
    assert df["seed"].dtype == np.int64
    assert df["score"].tolist() == [0.1 + 0.2, -3.5, 21.5]
    assert df["algo"].tolist() == ["dqn", "ppo", "random"]
    assert df.loc[1, "versions"] == 'torch=2.3, "cpu"\nbuild'  # commas, quotes and newlines survive
    assert np.isnan(df.loc[2, "train_env_steps"]) and np.isnan(df.loc[2, "wall_time_s"])
    assert df.loc[2, "run_dir"] == ""
    assert df.attrs["source"] == str(path.resolve())


def test_header_is_written_once(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    path.write_text("")  # an existing but empty file counts as new
    for seed in range(3):
        append_row(path, make_row(seed=seed))
    lines = lines_of(path)
    header = ",".join(LEADERBOARD_COLUMNS)
    assert lines[0] == header
    assert lines.count(header) == 1
    assert len(lines) == 4


def test_unknown_key_is_named_and_accepted_keys_listed(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    with pytest.raises(ValueError, match=r"unknown keys \['scroe'\]") as info:
        append_row(path, {**make_row(), "scroe": 1.0})
    assert "accepted keys" in str(info.value)
    assert "finished_at" in str(info.value)
    assert not path.exists()


def test_missing_key_is_named(tmp_path: Path) -> None:
    row = make_row()
    del row["crash_rate"]
    with pytest.raises(ValueError, match=r"missing keys \['crash_rate'\]"):
        append_row(tmp_path / "lb.csv", row)
    assert not (tmp_path / "lb.csv").exists()


def test_refuses_to_append_under_a_different_header(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    path.write_text("algo,score\ndqn,1.0\n")
    with pytest.raises(ValueError, match="header"):
        append_row(path, make_row())
    assert path.read_text() == "algo,score\ndqn,1.0\n"


def _append_many(path: str, worker: int, count: int, barrier: Any) -> None:
    barrier.wait()  # start together, so the appends really contend for the file
    for i in range(count):
        append_row(path, make_row(algo=f"w{worker}", seed=worker * 1000 + i, score=float(i)))


def test_concurrent_processes_lose_no_row(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    workers, per_worker = 4, 25
    ctx = multiprocessing.get_context("fork")
    barrier = ctx.Barrier(workers)
    procs = [ctx.Process(target=_append_many, args=(str(path), w, per_worker, barrier)) for w in range(workers)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0] * workers
    df = read_leaderboard(path)  # validates that every row is complete
    assert len(df) == workers * per_worker
    expected = {(f"w{w}", w * 1000 + i) for w in range(workers) for i in range(per_worker)}
    assert set(zip(df["algo"], df["seed"], strict=True)) == expected
    assert len(lines_of(path)) == 1 + workers * per_worker


def test_concurrent_threads_lose_no_row(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    barrier = threading.Barrier(6)
    threads = [threading.Thread(target=_append_many, args=(str(path), w, 10, barrier)) for w in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    df = read_leaderboard(path)
    assert len(df) == 60
    assert df["seed"].nunique() == 60


_KILLED_WRITER = textwrap.dedent(
    """
    import sys
    from ind_sb3.results.board_io import append_row
    from ind_sb3.results.schema import LEADERBOARD_COLUMNS
    path, start = sys.argv[1], int(sys.argv[2])
    blob = "x" * 50_000  # large rows make each write slow, so the kill is likely to land mid-write
    seed = start
    while True:
        row = dict.fromkeys(LEADERBOARD_COLUMNS, "")
        row.update(experiment="kill", algo="dqn", seed=seed, score=float(seed), versions=blob)
        append_row(path, row)
        seed += 1
    """
)


def _assert_complete(text: str) -> int:
    """Assert that ``text`` is a header plus whole kill-test rows with seeds counting up; return the count."""
    if not text:
        return 0
    assert text.endswith("\n")
    records = list(csv.reader(text.splitlines()))
    assert records[0] == LEADERBOARD_COLUMNS
    assert all(len(r) == len(LEADERBOARD_COLUMNS) for r in records[1:])
    seeds = [int(r[LEADERBOARD_COLUMNS.index("seed")]) for r in records[1:]]
    assert seeds == list(range(len(seeds)))
    assert all(len(r[LEADERBOARD_COLUMNS.index("versions")]) == 50_000 for r in records[1:])
    return len(seeds)


def test_sigkill_mid_append_leaves_only_complete_rows(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    rows_so_far = 0
    snapshots = 0
    for delay in (0.0, 0.013, 0.171):  # kills at different points of the write cycle
        proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(path), str(rows_so_far)], env=env)
        try:
            deadline = time.monotonic() + 60
            # Meanwhile, a reader must only ever see whole rows too (the file is replaced, never
            # rewritten in place); then the writer is killed at an arbitrary moment.
            while time.monotonic() < deadline:
                if path.exists():
                    if _assert_complete(path.read_text(encoding="utf-8")) >= rows_so_far + 5:
                        break
                    snapshots += 1
                time.sleep(0.002)
            time.sleep(delay)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        assert proc.returncode == -signal.SIGKILL
        count = _assert_complete(path.read_text(encoding="utf-8"))
        df = read_leaderboard(path)
        assert len(df) == count
        assert count > rows_so_far  # seeds 0..count-1 without gaps: no row lost or written twice
        rows_so_far = count
    assert snapshots > 10  # the reader really looked while the writer was busy
    # The killed writer's lock died with it: the next writer gets in at once.
    append_row(path, make_row(experiment="kill", seed=rows_so_far), timeout=5)
    assert len(read_leaderboard(path)) == rows_so_far + 1


# ----------------------------------------------------------------------------------------------
# Reading malformed files
# ----------------------------------------------------------------------------------------------

HEADER = ",".join(LEADERBOARD_COLUMNS)
N_COLUMNS = len(LEADERBOARD_COLUMNS)


def _good_line(**overrides: Any) -> str:
    row = make_row(**overrides)
    return ",".join("" if row[c] is None else str(row[c]) for c in LEADERBOARD_COLUMNS)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "no such file"),
        ("", "file is empty"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", "not a text CSV"),
        ("name,value\na,1\n", "missing required columns experiment, algo, seed"),
        (HEADER.replace(",crash_rate", "") + "\n", "missing required columns crash_rate"),
        (f"{HEADER}\n{_good_line(score='abc')}\n", "column score has non-numeric value 'abc' on line 2"),
        (f"{HEADER}\n{_good_line()}\n{_good_line()[:40]}\n", f"line 3 has .* fields but the header has {N_COLUMNS}"),
        (f"{HEADER}\n{_good_line()},extra\n", f"line 2 has {N_COLUMNS + 1} fields"),
        (f"{HEADER}\n{_good_line(seed=1.5)}\n", "seed on line 2 is '1.5'; expected an integer"),
        (f"{HEADER}\n{_good_line(seed='')}\n", "seed on line 2 is empty; expected an integer"),
        (f"{HEADER}\n{_good_line(algo='')}\n", "algo is empty on line 2"),
        (f"{HEADER}\n{_good_line(train_budget='1000 epochs')}\n", "train_budget on line 2 is '1000 epochs'"),
    ],
    ids=[
        "missing",
        "empty",
        "binary",
        "not-a-leaderboard",
        "missing-column",
        "non-numeric",
        "torn-row",
        "extra-field",
        "fractional-seed",
        "empty-seed",
        "empty-algo",
        "bad-budget",
    ],
)
def test_malformed_files_raise_one_clear_line(tmp_path: Path, content: str | bytes | None, match: str) -> None:
    path = tmp_path / "lb.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(LeaderboardError, match=match) as info:
        read_leaderboard(path)
    message = str(info.value)
    assert "\n" not in message
    assert "expected" in message
    assert isinstance(info.value, ValueError)


def test_directory_is_not_a_leaderboard(tmp_path: Path) -> None:
    with pytest.raises(LeaderboardError, match="not a regular file"):
        read_leaderboard(tmp_path)


def test_empty_metric_cells_are_missing_values(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    path.write_text(f"{HEADER}\n{_good_line(wall_time_s='')}\n")
    df = read_leaderboard(path)
    assert np.isnan(df.loc[0, "wall_time_s"])
    assert df["wall_time_s"].dtype == np.float64


# ----------------------------------------------------------------------------------------------
# Summaries and markdown
# ----------------------------------------------------------------------------------------------


def _frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame([make_row(**r) for r in rows], columns=LEADERBOARD_COLUMNS)


def test_summarize_ranks_by_iqm_not_mean() -> None:
    # "lucky" has the higher mean only thanks to one outlier seed; its IQM is lower.
    lucky = [{"algo": "lucky", "seed": s, "score": v} for s, v in enumerate([1, 2, 3, 4, 5, 6, 7, 500])]
    steady = [{"algo": "steady", "seed": s, "score": v} for s, v in enumerate([8, 9, 10, 11, 12, 13, 14, 15])]
    summary = summarize(_frame(lucky + steady), reps=500)
    assert summary["algo"].tolist() == ["steady", "lucky"]
    assert summary["rank"].tolist() == [1, 2]
    lucky_row = summary.set_index("algo").loc["lucky"]
    assert lucky_row["mean"] == pytest.approx(66.0)
    assert lucky_row["iqm"] == pytest.approx(4.5)
    assert lucky_row["n_seeds"] == 8
    assert lucky_row["std"] == pytest.approx(np.std([1, 2, 3, 4, 5, 6, 7, 500], ddof=1))
    for r in summary.itertuples():
        assert r.iqm_ci_low <= r.iqm <= r.iqm_ci_high
        assert r.mean_ci_low <= r.mean <= r.mean_ci_high
    assert summary.attrs["metric"] == "score"


def test_summarize_is_deterministic_and_per_experiment() -> None:
    rows = [
        {"experiment": e, "algo": a, "seed": s, "score": base + s}
        for e, offset in (("highway", 0.0), ("merge", 100.0))
        for a, base in (("dqn", 10.0 + offset), ("ppo", 20.0 + offset))
        for s in range(5)
    ]
    df = _frame(rows)
    summary = summarize(df, reps=300, seed=3)
    pd.testing.assert_frame_equal(summary, summarize(df, reps=300, seed=3))
    assert list(zip(summary["experiment"], summary["algo"], summary["rank"], strict=True)) == [
        ("highway", "ppo", 1),
        ("highway", "dqn", 2),
        ("merge", "ppo", 1),
        ("merge", "dqn", 2),
    ]
    # Means are per experiment, not pooled over both.
    assert summary["mean"].tolist() == pytest.approx([22.0, 12.0, 122.0, 112.0])
    assert summary["n_seeds"].tolist() == [5, 5, 5, 5]


def test_summarize_counts_a_rerun_seed_once_and_skips_missing_values() -> None:
    rows = [
        {"algo": "dqn", "seed": 0, "score": 1.0},
        {"algo": "dqn", "seed": 0, "score": 3.0},  # re-run of seed 0: the last row wins
        {"algo": "dqn", "seed": 1, "score": 5.0},
        {"algo": "dqn", "seed": 2, "score": float("nan")},  # no value: not a run to aggregate
    ]
    row = summarize(_frame(rows), reps=200).iloc[0]
    assert row["n_seeds"] == 2
    assert row["mean"] == pytest.approx(4.0)


def test_summarize_puts_the_lowest_crash_rate_first() -> None:
    rows = [{"algo": a, "seed": s, "crash_rate": c} for a, c in (("safe", 0.1), ("reckless", 0.6)) for s in range(3)]
    summary = summarize(_frame(rows), metric="crash_rate", reps=200)
    assert summary["algo"].tolist() == ["safe", "reckless"]
    assert summary.attrs["higher_is_better"] is False


def test_summarize_rejects_unknown_metric() -> None:
    with pytest.raises(LeaderboardError, match="missing columns nope"):
        summarize(_frame([{}]), metric="nope")


def test_to_markdown_formats_point_and_interval() -> None:
    rows = [{"algo": a, "seed": s, "score": base + s} for a, base in (("dqn", 10.0), ("pp|o", 30.0)) for s in range(4)]
    table = to_markdown(summarize(_frame(rows), reps=300))
    lines = table.splitlines()
    assert lines[0] == "| rank | algo | seeds | IQM score [95% CI] | mean score [95% CI] | std |"
    assert lines[1] == "| ---: | :--- | ---: | ---: | ---: | ---: |"
    assert len(lines) == 4
    interval = r"-?\d+\.\d \[-?\d+\.\d, -?\d+\.\d\]"
    assert re.fullmatch(rf"\| 1 \| pp\\\|o \| 4 \| {interval} \| {interval} \| \d+\.\d \|", lines[2])
    assert lines[3].startswith("| 2 | dqn | 4 | 11.5 [")
    assert "experiment" not in lines[0]  # shown only when there are several experiments


def test_to_markdown_gives_each_experiment_a_table_of_its_own() -> None:
    rows = [{"experiment": e, "algo": "dqn", "seed": s, "crash_rate": 0.05} for e in ("a", "b") for s in range(2)]
    table = to_markdown(summarize(_frame(rows), metric="crash_rate", reps=50))
    blocks = table.split("\n\n")
    assert [b.splitlines()[0] for b in blocks[::2]] == [
        f"**{e}, training budget 500 episodes, 10 evaluation episodes per run**" for e in "ab"
    ]
    assert blocks[1].splitlines()[0].startswith("| rank | algo | seeds |")
    assert "| 1 | dqn | 2 | 0.050 [0.050, 0.050] |" in blocks[1]  # small values get more decimals


def test_a_rules_row_is_ranked_with_the_baselines_behind_the_same_rules_and_idm() -> None:
    """A learner behind rules never shares a ranking with baselines that drove without them; IDM/MOBIL, whose
    vehicles drive themselves, joins every rules ranking of its road; another road is another ranking."""
    rows = [
        {"algo": "idle", "seed": s, "train_budget": "none", "config_hash": "e", "rules": "", "score": 20.0}
        for s in range(2)
    ]
    rows += [
        {"algo": "idle", "seed": s, "train_budget": "none", "config_hash": "r", "rules": "lane_change", "score": 30.0}
        for s in range(2)
    ]
    rows += [
        {"algo": "idm", "seed": s, "train_budget": "none", "config_hash": "e", "rules": "", "score": 34.0}
        for s in range(2)
    ]
    rows += [
        {"algo": "idqn-r", "seed": s, "train_budget": "10 episodes", "config_hash": "l", "rules": "lane_change"}
        | {"score": 38.0}
        for s in range(2)
    ]
    rows += [
        {"algo": "idqn", "seed": s, "train_budget": "10 episodes", "config_hash": "m", "rules": "", "score": 35.0}
        | {"road_hash": "dense"}
        for s in range(2)
    ]
    frame = _frame(rows)
    summary = summarize(frame, reps=50)
    rankings = {name: list(group["algo"]) for name, group in summary.groupby("experiment", sort=False)}
    assert rankings == {
        "highway3 (road r0ad)": ["idm", "idle"],
        "highway3 + rules lane_change (road r0ad)": ["idqn-r", "idm", "idle"],
        "highway3 (road dense)": ["idqn"],
    }
    ruled = summary[summary["experiment"] == "highway3 + rules lane_change (road r0ad)"]
    assert ruled.set_index("algo").loc["idle", "iqm"] == 30.0  # the idle runs behind the rules, not the others
    pairs = improvement(frame, reps=50)
    assert set(zip(pairs["learner"], pairs["baseline"], strict=True)) == {("idqn-r", "idm"), ("idqn-r", "idle")}


# ----------------------------------------------------------------------------------------------
# Plots
# ----------------------------------------------------------------------------------------------


def _write_episodes(run_dir: Path, level: float, episodes: int = 60, agents: int = 3, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    records = [
        {
            "episode": ep,
            "agent": f"agent_{a}",
            "algo": "x",
            "score": level * ep / episodes + rng.normal(0.0, 1.0),
            "length": 40,
            "crashed": False,
            "spawn_crash": False,
            "mean_speed": 25.0,
        }
        for ep in range(episodes)
        for a in range(agents)
    ]
    pd.DataFrame(records).to_csv(run_dir / "episodes.csv", index=False)


def _make_project(root: Path) -> Path:
    """A project with a leaderboard of dqn, ppo (with episodes.csv) and a random baseline (without)."""
    lb = root / "leaderboards" / "synthetic.csv"
    for algo, level in (("dqn", 10.0), ("ppo", 30.0), ("random", 0.0)):
        for seed in range(3):
            run_dir = "" if algo == "random" else f"runs/{algo}_s{seed}"  # relative to the project root
            if run_dir:
                _write_episodes(root / run_dir, level, seed=seed)
            budget = {"train_budget": "none", "train_episodes": 0} if algo == "random" else {}
            append_row(lb, make_row(algo=algo, seed=seed, score=level + seed, run_dir=run_dir, **budget))
    return lb


def test_plot_intervals_writes_a_png(tmp_path: Path) -> None:
    rows = [{"algo": a, "seed": s, "score": b + s} for a, b in (("dqn", 1.0), ("ppo", 5.0)) for s in range(3)]
    out = plot_intervals(summarize(_frame(rows), reps=100), tmp_path / "plots" / "iv.png")
    assert out == tmp_path / "plots" / "iv.png"
    assert_png(out)


def test_plot_intervals_refuses_an_empty_summary(tmp_path: Path) -> None:
    with pytest.raises(LeaderboardError, match="nothing to plot"):
        plot_intervals(summarize(_frame([])), tmp_path / "iv.png")


def test_learning_curves_resolve_relative_run_dirs_and_skip_baselines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lb = _make_project(tmp_path / "proj")
    monkeypatch.chdir(tmp_path)  # "runs/..." does not exist relative to here, only to the project root
    out = tmp_path / "curves.png"
    assert plot_learning_curves(read_leaderboard(lb), out, window=5) == ["dqn", "ppo"]
    assert_png(out)


def test_learning_curves_without_run_folders_write_nothing(tmp_path: Path) -> None:
    out = tmp_path / "curves.png"
    baselines = [{"algo": "idle", "train_budget": "none", "train_episodes": 0}, {"algo": "idm", "train_budget": "none"}]
    assert plot_learning_curves(_frame(baselines), out) == []
    assert not out.exists()  # no placeholder PNG
    out.write_bytes(b"a real plot")
    learners_without_folders = [{"algo": "dqn", "run_dir": str(tmp_path / "gone")}, {"algo": "ppo", "run_dir": ""}]
    assert plot_learning_curves(_frame(learners_without_folders), out) == []
    assert out.read_bytes() == b"a real plot"


def test_learning_curves_report_a_malformed_episodes_csv(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "episodes.csv").write_text("episode,agent\n0,a\n")
    with pytest.raises(LeaderboardError, match="missing columns score"):
        plot_learning_curves(_frame([{"run_dir": str(run_dir)}]), tmp_path / "c.png")


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------


def test_cli_prints_ranked_table_and_writes_both_pngs(tmp_path: Path) -> None:
    lb = _make_project(tmp_path / "proj")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    result = run_cli(lb, "--reps", "300", "--seed", "1", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    ranking = result.stdout.split("\n\n")[0]  # the probability-of-improvement table follows
    table = [line for line in ranking.splitlines() if line.startswith("| ")]
    assert [line.split(" | ")[1] for line in table[2:]] == ["ppo", "dqn", "random"]
    assert table[2].startswith("| 1 | ppo | 3 | 31.0 [")
    intervals = lb.parent / "synthetic_intervals.png"
    curves = lb.parent / "synthetic_curves.png"
    assert str(intervals) in result.stdout and str(curves) in result.stdout
    assert_png(intervals)
    assert_png(curves)


def test_cli_out_directory(tmp_path: Path) -> None:
    lb = _make_project(tmp_path / "proj")
    out = tmp_path / "report"
    assert main([str(lb), "--out", str(out), "--reps", "100", "--metric", "crash_rate"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["synthetic_curves.png", "synthetic_intervals_crash_rate.png"]


@pytest.mark.parametrize(
    ("case", "accepted"),
    [
        ("missing-file", "expected a leaderboard CSV"),
        ("malformed-csv", "expected one field per column"),
        ("header-only", "expected at least one row"),
        ("unknown-metric", "choose from"),
        ("negative-reps", "expected a positive integer"),
        ("zero-reps", "expected a positive integer"),
    ],
)
def test_cli_errors_are_one_line_with_exit_code_2(tmp_path: Path, case: str, accepted: str) -> None:
    lb = tmp_path / "lb.csv"
    args: list[str | Path] = [lb]
    if case == "malformed-csv":
        lb.write_text(f"{HEADER}\n{_good_line()[:30]}\n")
    elif case == "header-only":
        lb.write_text(HEADER + "\n")
    elif case != "missing-file":
        append_row(lb, make_row())
    if case == "unknown-metric":
        args += ["--metric", "sccore"]
    elif case == "negative-reps":
        args += ["--reps", "-3"]
    elif case == "zero-reps":
        args += ["--reps", "0"]
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    err_lines = result.stderr.strip().splitlines()
    assert len(err_lines) == 1, result.stderr
    assert err_lines[0].startswith("error: ")
    assert accepted in err_lines[0]
    assert result.stdout == ""
    assert not list(tmp_path.glob("*.png"))


# ----------------------------------------------------------------------------------------------
# Row identity, training budgets and boards of the older format
# ----------------------------------------------------------------------------------------------

LEGACY_HEADER = ",".join(LEGACY_COLUMNS)


def _legacy_line(**overrides: Any) -> str:
    row = make_row(**overrides)
    row["train_timesteps"] = row["train_env_steps"]  # the column's name before format 3
    return ",".join("" if row[c] is None else str(row[c]) for c in LEGACY_COLUMNS)


def test_committed_boards_stay_valid_and_keep_their_rankings() -> None:
    # Boards written before train_budget existed: learners trained 1000 episodes, baselines none.
    for name in ("paper", "light_traffic"):
        df = read_leaderboard(PROJECT_ROOT / "leaderboards" / f"{name}.csv")
        is_baseline = df["algo"].isin(["random", "idle", "slower", "idm"])
        assert set(df.loc[is_baseline, "train_budget"]) == {"none"}
        assert set(df.loc[~is_baseline, "train_budget"]) == {"1000 episodes"}
        summary = summarize(df, reps=300)
        assert summary["train_budget"].unique().tolist() == ["1000 episodes"]  # one ranking, as in the README
        assert (summary["n_seeds"] >= 3).all()


def test_the_readme_tables_are_the_committed_boards() -> None:
    """Every generated block of the README and of the documentation pages (rankings, probability of improvement,
    metrics, per-run tables, figures, cross-play) is what ``python -m ind_sb3.leaderboard --readme`` makes of the
    committed boards: no stale copies."""
    from ind_sb3.results.readme import find_blocks, update_pages

    pages = update_pages(PROJECT_ROOT / "README.md", PROJECT_ROOT / "leaderboards")
    stale = {str(page.path.relative_to(PROJECT_ROOT)): page.changed for page in pages if page.changed}
    assert not stale, f"generated blocks differ from the boards: {stale}; run python -m ind_sb3.leaderboard --readme"
    by_page = {page.path.relative_to(PROJECT_ROOT).as_posix(): find_blocks(page.text) for page in pages}
    assert [block.label for block in by_page["README.md"]] == ["board:*:headline"]
    boards = [path.stem for path in (PROJECT_ROOT / "leaderboards").glob("*.csv")]
    experiment_boards = [name for name in boards if "__" not in name and not name.endswith("_agents")]
    assert {"paper", "light_traffic", "intersection", "merge", "roundabout", "racetrack"} <= set(experiment_boards)
    for name in experiment_boards:  # one page per board, with every kind of table
        kinds = {block.kind for block in by_page[f"docs/boards/{name}.md"] if block.board == name}
        assert {"ranking", "improvement", "metrics", "runs", "figures", "crossplay"} <= kinds, name
    # Only the per-agent tables, drawn from run folders that are not in git, may stand without their data here.
    assert {label.split(":")[2] for page in pages for label in page.kept} <= {"agents"}


def test_row_identity_of_a_row_read_back_equals_the_written_one(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    row = make_row(eval_episodes=100, config_hash="0123abc")
    append_row(path, row)
    (read_back,) = read_leaderboard(path).to_dict("records")
    assert row_identity(read_back) == row_identity(row) == ("highway3", "dqn", 0, "500 episodes", 100, "0123abc")
    assert row_identity(make_row(train_budget="3 episodes")) != row_identity(row)


def test_legacy_board_is_read_with_budgets_from_train_episodes(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    path.write_text(
        f"{LEGACY_HEADER}\n{_legacy_line(train_episodes=1000)}\n{_legacy_line(algo='idle', train_episodes=0)}\n"
    )
    df = read_leaderboard(path)
    assert list(df.columns) == LEADERBOARD_COLUMNS
    assert df["train_budget"].tolist() == ["1000 episodes", "none"]


def test_the_first_append_to_a_legacy_board_rewrites_it_in_the_current_format(tmp_path: Path) -> None:
    path = tmp_path / "lb.csv"
    legacy_rows = [_legacy_line(train_episodes=1000), _legacy_line(algo="idm", train_episodes=0)]
    path.write_text("\n".join([LEGACY_HEADER, *legacy_rows, ""]))
    before = read_leaderboard(path)
    assert before.attrs["schema"] == 1
    append_row(path, make_row(seed=2, train_budget="5000 timesteps", train_episodes=131))
    assert lines_of(path)[0] == HEADER
    df = read_leaderboard(path)
    assert df.attrs["schema"] == SCHEMA_VERSION and df["schema"].tolist() == [SCHEMA_VERSION] * 3
    assert df["train_budget"].tolist() == ["1000 episodes", "none", "5000 timesteps"]
    assert df["seed"].tolist() == [0, 0, 2] and df["score"].tolist() == [21.5] * 3
    # The renamed column keeps its values; nothing here says what env the older rows ran on: no success rate.
    assert df["train_env_steps"].tolist() == [make_row()["train_env_steps"]] * 3
    assert df["success_rate"].isna().tolist() == [True, True, False]
    pd.testing.assert_frame_equal(df.iloc[:2], before, check_like=False)


def _issue_board() -> list[dict[str, Any]]:
    """The issue's board: 1000-episode idqn over 3 seeds and baselines, plus one 3-episode idqn seed 0."""
    rows = [
        {"algo": "idqn", "seed": s, "train_budget": "1000 episodes", "config_hash": "h1000", "score": v}
        for s, v in enumerate([15.9, 15.9, 16.9])
    ]
    rows += [{"algo": "idm", "seed": s, "train_budget": "none", "train_episodes": 0, "score": 23.8} for s in range(3)]
    rows.append({"algo": "idqn", "seed": 0, "train_budget": "3 episodes", "config_hash": "h3", "score": 9.9})
    return [{"eval_episodes": 100, **r} for r in rows]


def test_summarize_never_mixes_training_budgets() -> None:
    summary = summarize(_frame(_issue_board()), reps=300)
    by_budget = {b: group for b, group in summary.groupby("train_budget", sort=False)}
    assert list(by_budget) == ["3 episodes", "1000 episodes"]  # ascending budgets, one ranking each
    full = by_budget["1000 episodes"].set_index("algo")
    assert full.loc["idqn", "n_seeds"] == 3 and full.loc["idqn", "mean"] == pytest.approx(16.9 / 3 + 2 * 15.9 / 3)
    short = by_budget["3 episodes"].set_index("algo")
    assert short.loc["idqn", "n_seeds"] == 1 and short.loc["idqn", "mean"] == pytest.approx(9.9)
    # Baselines do not train: they are in every budget's ranking.
    assert full.loc["idm", "rank"] == short.loc["idm", "rank"] == 1
    table = to_markdown(summary)
    assert "**training budget 3 episodes, 100 evaluation episodes per run**" in table
    assert "**training budget 1000 episodes, 100 evaluation episodes per run**" in table
    assert table.count("| rank | algo |") == 2


def test_summarize_separates_evaluation_sizes_and_config_hashes() -> None:
    rows = [{"algo": "idle", "seed": s, "eval_episodes": 100, "train_budget": "none", "score": 10.0} for s in range(3)]
    rows += [{"algo": "idle", "seed": 0, "eval_episodes": 3, "train_budget": "none", "score": 2.0}]
    rows += [{"algo": "dqn", "seed": s, "config_hash": "aaa", "score": 20.0, "eval_episodes": 100} for s in range(2)]
    rows += [{"algo": "dqn", "seed": s, "config_hash": "bbb", "score": 30.0, "eval_episodes": 100} for s in range(2)]
    summary = summarize(_frame(rows), reps=100)
    at_100 = summary[summary["eval_episodes"] == 100]
    assert at_100.set_index("algo").loc["idle", "n_seeds"] == 3  # the 3-episode evaluation is not a fourth seed
    assert summary[summary["eval_episodes"] == 3]["n_seeds"].tolist() == [1]
    # The same name with other settings is two methods, never pooled into 4 seeds.
    assert sorted(zip(at_100["algo"], at_100["config_hash"], at_100["n_seeds"], strict=True))[:2] == [
        ("dqn", "aaa", 2),
        ("dqn", "bbb", 2),
    ]
    table = to_markdown(summary)
    assert "| dqn [bbb] | 2 |" in table and "| dqn [aaa] | 2 |" in table
    assert "| idle | 3 |" in table


def test_cli_on_the_issue_board_keeps_rankings_and_existing_plots(tmp_path: Path, capsys: Any) -> None:
    # The committed paper board plus a 3-episode idqn seed-0 row, as in the issue; plots already there.
    board = tmp_path / "leaderboards" / "paper.csv"
    board.parent.mkdir()
    board.write_bytes((PROJECT_ROOT / "leaderboards" / "paper.csv").read_bytes())
    quick = read_leaderboard(board).iloc[12].to_dict()  # idqn seed 0
    assert (quick["algo"], quick["seed"]) == ("idqn", 0)
    quick.update(train_budget="3 episodes", train_episodes=3, eval_episodes=100, score=3.5, config_hash="quick")
    append_row(board, {c: quick[c] for c in LEADERBOARD_COLUMNS})
    curves = board.parent / "paper_curves.png"
    intervals = board.parent / "paper_intervals.png"
    curves.write_bytes(b"the committed learning curves")
    intervals.write_bytes(b"the committed score intervals")

    committed = to_markdown(summarize(read_leaderboard(PROJECT_ROOT / "leaderboards" / "paper.csv"), reps=300))
    (idqn_row,) = [line for line in committed.splitlines() if "| idqn |" in line]
    assert main([str(board), "--reps", "300", "--runs"]) == 0
    out, err = capsys.readouterr()
    assert idqn_row in out  # the 1000-episode ranking is unchanged by the quick row
    assert "| idqn | 1 | 3.5 [3.5, 3.5] |" in out  # the quick run has a ranking of its own
    assert "2 separate rankings" in out
    assert "| idqn | 0 | 3 episodes |" in out and "| idqn | 0 | 1000 episodes |" in out  # per-run table
    assert "learning curves not drawn" in err and "left as it is" in err
    assert curves.read_bytes() == b"the committed learning curves"  # no placeholder over a real plot
    assert_png(intervals)  # the score plot is the command's own output

    intervals.write_bytes(b"the committed score intervals")
    assert main([str(board), "--reps", "100", "--metric", "crash_rate"]) == 0
    assert intervals.read_bytes() == b"the committed score intervals"  # another metric, another file
    assert_png(board.parent / "paper_intervals_crash_rate.png")


def test_cli_does_not_replace_curves_with_fewer_runs(tmp_path: Path, capsys: Any) -> None:
    lb = _make_project(tmp_path / "proj")
    import shutil

    shutil.rmtree(tmp_path / "proj" / "runs" / "ppo_s2")
    curves = lb.parent / "synthetic_curves.png"
    curves.write_bytes(b"drawn from all six runs")
    assert main([str(lb), "--reps", "50"]) == 0
    err = capsys.readouterr().err
    assert "1 of 6 learner runs have no run folder here (ppo seed 2)" in err and "--out DIR" in err
    assert curves.read_bytes() == b"drawn from all six runs"
    assert main([str(lb), "--reps", "50", "--out", str(tmp_path / "partial")]) == 0  # asked for elsewhere
    assert_png(tmp_path / "partial" / "synthetic_curves.png")
