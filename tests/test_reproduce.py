"""``python -m ind_sb3.reproduce``: a board row made again from the row alone, compared cell by cell."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml

from ind_sb3.benchmark import main as benchmark_main
from ind_sb3.benchmark.cli import build_parser, plan
from ind_sb3.reproduce import main
from ind_sb3.results.board_io import read_leaderboard

from .helpers import PROJECT_ROOT

TINY = {
    "name": "tiny",
    "env": {"vehicles_count": 5, "duration": 5, "controlled_vehicles": 2},
    "algo": "dqn",
    "episodes": 2,
    "hyperparams": {"dqn": {"learning_starts": 5}},
}


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A project with one experiment YAML and a board of an IDQN row and an IDLE row made by the benchmark."""
    root = tmp_path_factory.mktemp("made")
    (root / "experiments").mkdir()
    (root / "experiments" / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    args = ["--config", str(root / "experiments" / "tiny.yaml"), "--algos", "idqn", "idle", "--seeds", "1"]
    args += ["--eval-episodes", "3", "--workers", "1", "--out", str(root / "runs")]
    args += ["--leaderboards", str(root / "leaderboards"), "--no-progress"]
    assert benchmark_main(args) == 0
    return root


@pytest.fixture
def project(made: Path, tmp_path: Path) -> Path:
    """A copy of :func:`made`'s experiments and boards for one test to change."""
    for folder in ("experiments", "leaderboards"):
        shutil.copytree(made / folder, tmp_path / folder)
    return tmp_path


def test_a_row_is_made_again_equal_and_the_board_is_only_read(project: Path, capsys) -> None:
    board = project / "leaderboards" / "tiny__eval3.csv"
    before = board.read_bytes()
    out = project / "again"
    assert main([str(board), "idqn", "--seed", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "every compared cell is equal: the row is reproduced" in printed
    assert "| score |" in printed and "DIFFERS" not in printed
    assert board.read_bytes() == before  # the board is read, never written
    old, new = read_leaderboard(board), read_leaderboard(out / "reproduced.csv")
    old = old[old["algo"] == "idqn"].iloc[0]
    assert len(new) == 1 and new["score"].iloc[0] == old["score"] and new["config_hash"].iloc[0] == old["config_hash"]
    # A trained run left no held-out curve: the reproduction skips it (it changes no training).
    assert not (Path(new["run_dir"].iloc[0]) / "evaluations.csv").exists()


def test_a_row_that_differs_is_named_and_exits_1(project: Path, capsys) -> None:
    board = project / "leaderboards" / "tiny__eval3.csv"
    rows = pd.read_csv(board)
    rows.loc[rows["algo"] == "idle", "score"] += 1.0  # as if made by other code or another CPU
    rows.to_csv(board, index=False)
    assert main([str(board), "idle", "--seed", "1", "--out", str(project / "again")]) == 1
    printed = capsys.readouterr().out
    assert "| score |" in printed and "DIFFERS" in printed
    assert "1 of the compared cells differ: score" in printed


def test_the_dry_run_prints_the_benchmark_command_of_the_same_cell(project: Path, capsys, monkeypatch) -> None:
    board = project / "leaderboards" / "tiny__eval3.csv"
    monkeypatch.chdir(project)
    assert main([str(board), "idqn", "--seed", "1", "--dry-run", "--out", "x"]) == 0
    printed = capsys.readouterr().out
    command = next(line.strip() for line in printed.splitlines() if "ind_sb3.benchmark" in line)
    assert command.startswith("python -m ind_sb3.benchmark --config experiments/tiny.yaml --algos idqn --seeds 1")
    (cell,) = plan(build_parser().parse_args(shlex.split(command)[3:]))
    assert (cell.method, cell.seed, cell.episodes, cell.eval_episodes, cell.eval_every) == ("idqn", 1, 2, 3, 0)
    assert not (project / "x").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["idqm", "--seed", "1"], "no row of algo 'idqm' (did you mean 'idqn'?) on the board; its algos: idle, idqn"),
        (["idqn", "--seed", "4"], "no row of idqn with seed 4; its seeds: 1"),
        (["idqn", "--seed", "-1"], "--seed must be an integer >= 0, got -1"),
        (["idqn", "--seed", "1", "--experiments", "nowhere"], "no folder nowhere of experiment YAMLs"),
    ],
)
def test_bad_input_is_one_line(project: Path, capsys, args: list[str], message: str) -> None:
    assert main([str(project / "leaderboards" / "tiny__eval3.csv"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_row_whose_yaml_changed_is_refused_in_one_line(project: Path, capsys) -> None:
    changed = {**TINY, "hyperparams": {"dqn": {"learning_starts": 6}}}  # another config hash
    (project / "experiments" / "tiny.yaml").write_text(yaml.safe_dump(changed))
    assert main([str(project / "leaderboards" / "tiny__eval3.csv"), "idqn", "--seed", "1"]) == 2
    err = capsys.readouterr().err
    assert "no experiment YAML under" in err and "gives this row's identity" in err and err.count("\n") == 1
    assert main([str(project / "leaderboards" / "nope.csv"), "idqn", "--seed", "1"]) == 2
    assert "no board" in capsys.readouterr().err


@pytest.mark.parametrize("content", [bytes(range(256)) * 4, b"not,a\nboard,at all\n"])
def test_a_file_that_is_not_a_board_is_one_line(tmp_path: Path, capsys, content: bytes) -> None:
    board = tmp_path / "leaderboards" / "x.csv"
    board.parent.mkdir()
    board.write_bytes(content)
    assert main([str(board), "idqn", "--seed", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err


def test_every_committed_row_is_made_by_a_committed_experiment() -> None:
    """Each row of every committed board has an experiment YAML under experiments/ whose cell has its identity,
    config hash included, so ``python -m ind_sb3.reproduce`` can make it again; editing a YAML that made committed
    rows fails here."""
    from ind_sb3.benchmark.cells import row_cell
    from ind_sb3.results.ranking import latest_runs

    root = Path(__file__).resolve().parents[1]
    boards = [path for path in sorted((root / "leaderboards").glob("*.csv")) if not path.stem.endswith("_agents")]
    assert len(boards) >= 6
    orphans = [
        f"{board.name}: {row['algo']} seed {row['seed']} ({row['train_budget']}, {row['config_hash']})"
        for board in boards
        for row in latest_runs(read_leaderboard(board)).to_dict("records")
        if row_cell(row, root / "experiments") is None
    ]
    assert not orphans, orphans


def test_an_algo_and_seed_of_several_cells_asks_for_the_config_hash(project: Path, capsys) -> None:
    board = project / "leaderboards" / "tiny__eval3.csv"
    rows = pd.read_csv(board)
    other = rows[rows["algo"] == "idqn"].assign(config_hash="beef")  # the same name with another configuration
    pd.concat([rows, other]).to_csv(board, index=False)
    assert main([str(board), "idqn", "--seed", "1", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "idqn seed 1 has rows of 2 cells; choose one: --config-hash " in err and "--config-hash beef" in err
    real = str(rows.loc[rows["algo"] == "idqn", "config_hash"].iloc[0])
    assert main([str(board), "idqn", "--seed", "1", "--dry-run", "--config-hash", real]) == 0
    assert f"config hash {real}" in capsys.readouterr().out
    assert main([str(board), "idqn", "--seed", "1", "--dry-run", "--config-hash", "cafe"]) == 2
    assert "with config hash cafe" in capsys.readouterr().err


def test_experiment_variants_hold_only_what_they_change(tmp_path: Path) -> None:
    """``base:`` chains resolve to the full experiment (nested keys merged one by one); cycles and bad values are
    one line; a committed variant resolves to the same config hash as its full text would."""
    import yaml

    from ind_sb3.config import ConfigError, load_yaml
    from ind_sb3.experiment import experiment_record, load_experiment
    from ind_sb3.results.hashes import config_hash

    (tmp_path / "sub").mkdir()
    (tmp_path / "root.yaml").write_text(yaml.safe_dump({"name": "x", "episodes": 3, "env": {"duration": 5}}))
    (tmp_path / "sub" / "mid.yaml").write_text("base: ../root.yaml\nenv:\n  vehicles_count: 7\n")
    (tmp_path / "leaf.yaml").write_text("base: sub/mid.yaml\nepisodes: 4\n")
    assert load_yaml(tmp_path / "leaf.yaml") == {
        "name": "x",
        "episodes": 4,
        "env": {"duration": 5, "vehicles_count": 7},
    }
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\nepisodes: 2\n")
    with pytest.raises(ConfigError, match="makes a cycle of bases") as cycle:
        load_yaml(tmp_path / "a.yaml")
    assert "\n" not in str(cycle.value)
    (tmp_path / "bad.yaml").write_text("base: 3\n")
    with pytest.raises(ConfigError, match="must be the path of the YAML it varies"):
        load_yaml(tmp_path / "bad.yaml")
    (tmp_path / "gone.yaml").write_text("base: nowhere.yaml\n")
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_yaml(tmp_path / "gone.yaml")
    # a committed variant: its resolved data, written out in full, is the same experiment
    variant = PROJECT_ROOT / "experiments" / "light_traffic_shields_merges.yaml"
    assert "base:" in variant.read_text() and len(variant.read_text().splitlines()) < 15
    full = tmp_path / "full.yaml"
    full.write_text(yaml.safe_dump(load_yaml(variant)))
    assert config_hash(experiment_record(load_experiment(variant))) == config_hash(
        experiment_record(load_experiment(full))
    )


def test_rows_record_their_cpu_and_reproduce_says_when_it_differs() -> None:
    from ind_sb3.benchmark.row import versions_cell
    from ind_sb3.reproduce import cpu_note
    from ind_sb3.results.run_folder import cpu_label

    here = cpu_label()
    assert f"cpu={here}" in versions_cell().split(";") and ";" not in here and "=" not in here
    assert cpu_note(versions_cell()) == ""
    assert "does not record its CPU" in cpu_note("python=3.11.7;torch=2.13.0+cpu")
    assert "was made on Other CPU/AVX512" in cpu_note("python=3.11.7;cpu=Other CPU/AVX512")
