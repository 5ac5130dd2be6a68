"""The zoo: a board row's run folders with a model card, loadable, evaluable, used by cross-play."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml

from ind_sb3 import crossplay, zoo
from ind_sb3.evaluation.runs import evaluate_run_dir

from .helpers import tiny_board


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return tiny_board(tmp_path_factory.mktemp("zooboard"), seeds=(0, 1))


def _runs(board: Path) -> list[str]:
    return list(pd.read_csv(board)["run_dir"])


def test_a_row_goes_to_the_zoo_with_its_card_and_evaluates_to_the_boards_numbers(board, tmp_path, capsys):
    shelf = tmp_path / "zoo"
    assert zoo.main(["add", str(board), "idqn", "--runs", *_runs(board), "--zoo", str(shelf)]) == 0
    runs = zoo.zoo_runs(board.stem, "idqn", shelf)
    assert sorted(runs) == [0, 1]
    assert not any((run / "checkpoints").exists() or (run / "logs").exists() for run in runs.values())
    card = (shelf / board.stem / "idqn" / "README.md").read_text()
    rows = pd.read_csv(board)
    for _, row in rows.iterrows():
        assert f"| {row['seed']} | {row['score']:.2f} | {row['crash_rate']:.3f} |" in card
    assert f"python -m ind_sb3.evaluate zoo/{board.stem}/idqn/s0" in card and "learning_rate" in card
    exp, models = zoo.load_zoo(board.stem, "idqn", 1, shelf)
    assert exp.seed == 1 and sorted(models) == ["agent_0", "agent_1"]
    copy = shutil.copytree(runs[1], tmp_path / "again")
    _, summary = evaluate_run_dir(copy, episodes=2, seed=1, overwrite=True)  # the zoo run is the row's run
    assert round(summary["joint"]["score"], 6) == pytest.approx(rows.loc[rows["seed"] == 1, "score"].iloc[0])
    capsys.readouterr()
    assert zoo.main(["list", "--zoo", str(shelf)]) == 0
    assert f"| {board.stem} | idqn | 0, 1 |" in capsys.readouterr().out
    # kept unless asked
    assert zoo.main(["add", str(board), "idqn", "--runs", *_runs(board), "--zoo", str(shelf)]) == 2
    assert "--force" in capsys.readouterr().err
    with pytest.raises(zoo.ConfigError, match="no tiny__eval2/idqn seed 7"):
        zoo.load_zoo(board.stem, "idqn", 7, shelf)


def test_a_run_that_does_not_give_the_rows_score_is_refused(board, tmp_path, capsys):
    run = shutil.copytree(_runs(board)[0], tmp_path / "run")
    summary_file = run / "eval" / "seed0__ep2" / "eval_summary.yaml"
    data = yaml.safe_load(summary_file.read_text())
    data["summary"]["joint"]["score"] += 0.5
    summary_file.write_text(yaml.safe_dump(data))
    assert zoo.main(["add", str(board), "idqn", "--runs", str(run), "--zoo", str(tmp_path / "zoo")]) == 2
    err = capsys.readouterr().err
    assert "not the row's run" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "zoo").exists()


def test_crossplay_takes_the_zoos_runs_when_the_rows_are_not_here(board, tmp_path, monkeypatch, capsys):
    shelf = tmp_path / "zoo"
    assert zoo.main(["add", str(board), "idqn", "--runs", *_runs(board), "--zoo", str(shelf)]) == 0
    moved = tmp_path / board.name
    frame = pd.read_csv(board)
    frame["run_dir"] = "runs/elsewhere/" + frame["seed"].astype(str)
    frame.to_csv(moved, index=False)
    assert crossplay.main([str(moved), "idqn", "--episodes", "1", "--out", str(tmp_path / "cp")]) == 2
    assert "the zoo has none" in capsys.readouterr().err
    monkeypatch.setattr(zoo, "ZOO_DIR", shelf)
    assert crossplay.main([str(moved), "idqn", "--episodes", "1", "--out", str(tmp_path / "cp")]) == 0
    cells = pd.read_csv(tmp_path / "cp.csv")
    assert len(cells) == 4 and all(str(shelf) in d for d in cells["eval_dir"])
