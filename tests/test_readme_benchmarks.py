"""The performance page's generated tables: the benchmark scripts write their measurements to results files, and
``python -m ind_sb3.leaderboard --readme`` renders them into the ``bench:`` blocks (``--check`` fails when stale)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ind_sb3 import leaderboard
from ind_sb3.results.readme import update_pages
from ind_sb3.results.readme_benchmarks import (
    RESULTS_DIR,
    RESULTS_DIR_VARIABLE,
    Measurement,
    performance_markdown,
    read_results,
    write_result,
)
from ind_sb3.results.schema import LeaderboardError

PAGE = "# Performance\n\n<!-- bench:performance -->\n<!-- /bench -->\n\n<!-- bench:profile -->\n<!-- /bench -->\n"


def project(tmp_path: Path) -> Path:
    """A checkout with a README, the performance page and an empty leaderboards/ folder."""
    (tmp_path / "leaderboards").mkdir()
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "performance.md").write_text(PAGE)
    readme = tmp_path / "README.md"
    readme.write_text("# Project\n")
    return readme


def test_a_result_round_trips_with_its_command_machine_and_load(tmp_path: Path) -> None:
    rows = [Measurement("observation per step", 14.5, 0.38, "ms", 38.2, same_results=True)]
    path = write_result("bench_observation", rows, [2.5, 2.0, 1.5], ["--steps", "20"], tmp_path)
    assert path == tmp_path / "bench_observation.yaml"
    (result,) = read_results(tmp_path)
    assert result.measurements == rows
    assert result.command == "python -m benchmarks.bench_observation --steps 20"
    assert result.load_average["start"] == [2.5, 2.0, 1.5] and len(result.load_average["end"]) == 3
    assert result.machine["cores"] >= 1 and result.machine["cpu"]
    table = performance_markdown([result])
    assert "| observation per step | 14.5 ms | 0.38 ms | 38.2x | yes | `bench_observation` |" in table
    assert "load average 2.50 before" in table and "`python -m benchmarks.bench_observation --steps 20`" in table


def test_the_blocks_are_rewritten_from_the_results_and_check_fails_until_then(tmp_path: Path, capsys) -> None:
    readme = project(tmp_path)
    results = tmp_path / RESULTS_DIR
    write_result("bench_env", [Measurement("env steps/s", 30.0, 120.0, "steps/s", 4.0, True)], [1.0] * 3, [], results)
    profile = {"config": "experiments/paper.yaml", "method": "idqn", "wall_s": 200.0, "train_env_steps": 7000}
    shares = {"sim: polygon tests": 0.25, "SB3: DQN gradient steps": 0.75}
    write_result(
        "profile_cell", [], [1.0] * 3, [], results, name="profile_cell__paper__idqn", shares=shares, cell=profile
    )
    (page,) = update_pages(readme, tmp_path / "leaderboards")
    assert page.changed == ["bench:performance", "bench:profile"]
    assert "| env steps/s | 30 steps/s | 120 steps/s | 4.00x | yes | `bench_env` |" in page.text
    assert "| sim: polygon tests | 25.0% |" in page.text and "| part | paper, idqn |" in page.text
    assert "profile_cell" not in page.text.split("<!-- bench:profile -->")[0]  # a profile has no ratio rows
    assert leaderboard.main(["--readme", str(readme), "--check"]) == 1
    assert "bench:performance" in capsys.readouterr().out
    assert leaderboard.main(["--readme", str(readme)]) == 0
    assert leaderboard.main(["--readme", str(readme), "--check"]) == 0


def test_a_malformed_results_file_or_an_unknown_kind_is_one_line(tmp_path: Path) -> None:
    readme = project(tmp_path)
    results = tmp_path / RESULTS_DIR
    results.mkdir(parents=True)
    (results / "bench_env.yaml").write_text(yaml.safe_dump({"script": "bench_env"}))
    with pytest.raises(LeaderboardError, match=r"bench_env.yaml: not a benchmark results file .*python -m benchmarks"):
        update_pages(readme, tmp_path / "leaderboards")
    (results / "bench_env.yaml").unlink()
    (tmp_path / "docs" / "performance.md").write_text("<!-- bench:speed -->\n<!-- /bench -->\n")
    with pytest.raises(LeaderboardError, match="unknown kind 'speed'; expected one of performance, profile"):
        update_pages(readme, tmp_path / "leaderboards")


def test_a_benchmark_script_writes_its_results_where_the_variable_says(tmp_path: Path, monkeypatch) -> None:
    from benchmarks import bench_observation

    monkeypatch.setenv(RESULTS_DIR_VARIABLE, str(tmp_path))
    bench_observation.main(["--steps", "2", "--repeats", "1"])
    (result,) = read_results(tmp_path)
    (row,) = result.measurements
    assert result.command == "python -m benchmarks.bench_observation --steps 2 --repeats 1"
    assert row.same_results is True and row.ratio == pytest.approx(row.reference / row.ours)


def test_the_committed_results_are_on_the_performance_page() -> None:
    root = Path(__file__).resolve().parents[1]
    results = read_results(root / RESULTS_DIR)
    assert {"bench_env", "bench_observation", "bench_memory", "bench_coordinator"} <= {r.script for r in results}
    page = (root / "docs" / "performance.md").read_text()
    for result in results:
        assert f"`{result.command}`" in page
