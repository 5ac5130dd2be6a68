"""The run folder's paths and names, made in one place, and the one atomic write every writer uses."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from ind_sb3.learners.agents import set_logger
from ind_sb3.results.atomic import atomic_path, atomic_rename, atomic_write_bytes, atomic_write_text
from ind_sb3.results.run_folder import RunFolder, pack_run_folder, unpack_run_folder
from ind_sb3.results.run_paths import INSIDE, RunPaths, evaluation_setting, run_folder_name


def test_run_paths_name_the_documented_layout(tmp_path: Path) -> None:
    paths = RunPaths(tmp_path)
    named = {
        paths.config: "config.yaml",
        paths.command: "command.txt",
        paths.versions: "versions.yaml",
        paths.episodes: "episodes.csv",
        paths.evaluations: "evaluations.csv",
        paths.summary: "summary.yaml",
        paths.learning_curve: "learning_curve.png",
        paths.model("agent_1"): "models/agent_1.zip",
        paths.model("shared"): "models/shared.zip",
        paths.log_dir("agent_0"): "logs/agent_0",
        paths.run_record: "checkpoints/run.yaml",
        paths.latest_checkpoint: "checkpoints/latest",
        paths.checkpoint(120).root: "checkpoints/episode_000120",
        paths.checkpoint(120).state: "checkpoints/episode_000120/state.pkl",
        paths.checkpoint(120).manifest: "checkpoints/episode_000120/manifest.yaml",
        paths.checkpoint(4).model("agent_0"): "checkpoints/episode_000004/models/agent_0.zip",
        paths.checkpoint(4).replay_buffer("agent_0"): "checkpoints/episode_000004/replay/agent_0.pkl",
        paths.evaluation("seed999__ep100"): "eval/seed999__ep100",
        paths.evaluation(
            evaluation_setting(999, 100, {"b": True, "a": 1}, "__p")
        ): "eval/seed999__ep100__a-1__b-true__p",
        paths.evaluation_csv(999, 100): "eval/seed999__ep100/eval.csv",
        paths.replay("seed999__episode3"): "replay/seed999__episode3",
    }
    assert {str(path.relative_to(tmp_path)): name for path, name in named.items()} == {n: n for n in named.values()}
    assert str(INSIDE.evaluation_csv(3, 50)) == "eval/seed3__ep50/eval.csv" and str(INSIDE.config) == "config.yaml"


def test_run_folder_names() -> None:
    assert run_folder_name("light_traffic", ["dqn", "dqn"], 3, "x") == "light_traffic__dqn__s3__x"
    assert run_folder_name("light_traffic", ["dqn", "ppo"], 0, "x") == "light_traffic__dqn-ppo__s0__x"
    assert run_folder_name("merge", "ps-dqn", 1, "abc123") == "merge__ps-dqn__s1__abc123"
    stamped = run_folder_name("merge", "dqn", 1).split("__")[-1]
    assert len(stamped) == 15 and stamped[8] == "-" and stamped.replace("-", "").isdigit()


def test_a_run_folder_writes_where_its_paths_say(tmp_path: Path) -> None:
    folder = RunFolder(tmp_path, "exp__dqn__s0__t")
    folder.write_start({"env_id": "highway-v0"}, ["python", "-m", "ind_sb3.run"])
    folder.write_summary({"episodes": 1})
    paths = RunPaths(folder.path)
    assert folder.path == tmp_path / "exp__dqn__s0__t"
    assert all(p.is_file() for p in (paths.config, paths.command, paths.versions, paths.summary))
    assert paths.models.is_dir() and paths.logs.is_dir()
    assert paths.command.read_text() == "python -m ind_sb3.run\n"


def test_a_packed_run_folder_leaves_its_checkpoints_behind(tmp_path: Path) -> None:
    source = RunPaths(tmp_path / "worker" / "run")
    source.checkpoint(2).models.mkdir(parents=True)
    source.checkpoint(2).state.write_bytes(b"state")
    source.models.mkdir()
    source.model("agent_0").write_bytes(b"model")
    source.summary.write_text("episodes: 2\n")
    files = pack_run_folder(source.root)
    assert files == {"models/agent_0.zip": b"model", "summary.yaml": b"episodes: 2\n"}
    copy = RunPaths(unpack_run_folder(tmp_path / "driver" / "run", files))
    assert copy.model("agent_0").read_bytes() == b"model" and not copy.checkpoints.exists()


def test_an_atomic_write_replaces_whole_and_leaves_nothing_beside(tmp_path: Path) -> None:
    target = tmp_path / "board.csv"
    atomic_write_text(target, "old\n")
    os.chmod(target, 0o600)
    atomic_write_bytes(target, b"new\n", sync_dir=True, mode=stat.S_IMODE(target.stat().st_mode))
    assert target.read_bytes() == b"new\n"
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["board.csv"]


def test_a_failed_atomic_write_keeps_the_old_file_and_removes_its_temporary(tmp_path: Path) -> None:
    target = tmp_path / "summary.yaml"
    target.write_text("old\n")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.yaml"]


def test_an_atomic_rename_moves_the_whole_file_and_replaces_the_target(tmp_path: Path) -> None:
    source, target = tmp_path / "progress.csv", tmp_path / "progress.part1.csv"
    source.write_text("a,b\n1,2\n")
    target.write_text("old\n")
    atomic_rename(source, target, sync_dir=True)
    assert target.read_text() == "a,b\n1,2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["progress.part1.csv"]


def test_a_resumed_runs_progress_csv_is_kept_as_the_next_part(tmp_path: Path) -> None:
    class Model:  # set_logger only hands the model its logger
        def set_logger(self, logger: object) -> None:
            self.logger = logger

    folder = tmp_path / "logs" / "agent_0"
    folder.mkdir(parents=True)
    (folder / "progress.part1.csv").write_text("first\n")
    (folder / "progress.csv").write_text("second\n")
    model = Model()
    set_logger(model, lambda name: tmp_path / "logs" / name, "agent_0")  # type: ignore[arg-type]
    model.logger.close()  # type: ignore[attr-defined]
    assert (folder / "progress.part1.csv").read_text() == "first\n"
    assert (folder / "progress.part2.csv").read_text() == "second\n"
    assert not any(p.name.startswith(".") for p in folder.iterdir())


def test_an_atomic_folder_replaces_the_folder_of_its_name(tmp_path: Path) -> None:
    final = tmp_path / "episode_000004"
    final.mkdir()
    (final / "stale").write_text("x")
    with atomic_path(final) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".episode_000004.tmp")
        tmp.mkdir()
        (tmp / "state.pkl").write_bytes(b"s")
    assert sorted(p.name for p in final.iterdir()) == ["state.pkl"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_000004"]


def test_files_are_replaced_only_through_the_atomic_module() -> None:
    package = Path(__file__).resolve().parent.parent / "ind_sb3"
    own = package / "results" / "atomic.py"
    renames = ("os.replace(", "os.rename(", "mkstemp(", ".tmp{")
    found = [
        f"{path.relative_to(package)}: {needle}"
        for path in sorted(package.rglob("*.py"))
        if path != own
        for needle in renames
        if needle in path.read_text()
    ]
    assert found == []
