"""Episode records and metrics: the scenario's success, and run folders written before it existed."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ind_sb3.evaluation.loop import summarize_episodes
from ind_sb3.results.metrics import EPISODE_COLUMNS, METRIC_INFO, METRICS, EpisodeRecord, EpisodeTracker
from ind_sb3.results.run_folder import RunFolder


def _info(success: bool | None = None) -> dict[str, object]:
    info: dict[str, object] = {"speed": 20.0, "right_lane": True, "crashed": False, "spawn_crash": False}
    info["distance"] = 100.0
    if success is not None:
        info["success"] = success
    return info


def test_the_tracker_records_success_from_the_last_step() -> None:
    tracker = EpisodeTracker(["a", "b"], {"a": "dqn", "b": "dqn"})
    tracker.reset()
    assert (
        tracker.step(
            {"a": 1.0, "b": 1.0}, {"a": False, "b": False}, {"a": False, "b": False}, {"a": _info(), "b": _info()}
        )
        == []
    )
    done = tracker.step(
        {"a": 1.0, "b": 1.0}, {"a": False, "b": False}, {"a": True, "b": True}, {"a": _info(True), "b": _info()}
    )
    assert [(r.agent, r.success) for r in done] == [("a", True), ("b", False)]  # no key: not a success


def test_success_rate_is_a_metric_of_the_summaries() -> None:
    assert "success_rate" in METRICS and METRIC_INFO["success_rate"].higher_is_better
    records = [
        EpisodeRecord(e, a, "dqn", 1.0, 5, not ok, False, ok, 20.0, 100.0, 0.5, success=ok)
        for e, ok in enumerate([True, False, True, True])
        for a in ("a", "b")
    ]
    import pandas as pd

    summary = summarize_episodes(pd.DataFrame([dataclasses.asdict(r) for r in records]))
    assert summary["joint"]["success_rate"] == pytest.approx(3 / 4)
    assert summary["a"]["success_rate"] == pytest.approx(3 / 4)


def test_a_run_folder_from_before_the_success_column_resumes_in_its_own_format(tmp_path: Path) -> None:
    folder = RunFolder.create(tmp_path / "run")
    old_columns = list(EPISODE_COLUMNS[: EPISODE_COLUMNS.index("success")])
    rows = [
        "0,agent_0,dqn,1.5,3,True,False,False,20.0,60.0,0.5,",
        "1,agent_0,dqn,2.5,4,False,False,True,21.0,80.0,0.25,",
    ]
    folder.episodes_csv.write_text("\n".join([",".join(old_columns), *rows, ""]))
    resumed = RunFolder.reopen(folder.path)
    kept = resumed.keep_episodes_before(1)
    assert [(r.episode, r.score, r.success) for r in kept] == [(0, 1.5, False)]
    resumed.append_episodes([dataclasses.replace(kept[0], episode=1, success=True)])
    lines = folder.episodes_csv.read_text().splitlines()
    assert lines[0] == ",".join(old_columns) and len(lines) == 3  # never a success cell it did not record
    assert all(line.count(",") == len(old_columns) - 1 for line in lines)
