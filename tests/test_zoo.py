"""The zoo: a board row's run folders with a model card, loadable, evaluable, used by cross-play."""

from __future__ import annotations

import io
import shutil
import subprocess
import zipfile
from pathlib import Path

import pandas as pd
import pytest
import torch
import yaml

from ind_sb3 import crossplay, zoo
from ind_sb3.evaluation.runs import evaluate_run_dir
from ind_sb3.results.board_io import read_leaderboard

from .helpers import PROJECT_ROOT, tiny_board


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return tiny_board(tmp_path_factory.mktemp("zooboard"), seeds=(0, 1))


def _state(data: bytes) -> dict[str, torch.Tensor]:
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)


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
    assert f"python -m ind_sb3.zoo evaluate {board.stem}/idqn/s0" in card and "learning_rate" in card
    assert "## Rules\n\nNo rules" in card and "# seed 1\n" in card  # no rules; each seed's command
    iqm = zoo.aggregate_runs(rows["score"].to_numpy(), reps=zoo.BOOTSTRAP_REPS)
    assert f"| `idqn` | 0, 1 | {iqm.iqm:.2f} [{iqm.iqm_ci_low:.2f}, {iqm.iqm_ci_high:.2f}] |" in card
    frame = shelf / board.stem / "idqn" / "frame.png"
    assert frame.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](frame.png)" in card
    source = Path(_runs(board)[1]) / "models" / "agent_0.zip"
    slim = runs[1] / "models" / "agent_0.zip"
    with zipfile.ZipFile(source) as a, zipfile.ZipFile(slim) as b:
        assert a.namelist() == b.namelist()
        run_weights, zoo_weights = (_state(z.read("policy.pth")) for z in (a, b))
    online = [k for k in run_weights if not k.startswith("q_net_target.")]
    assert online and all(torch.equal(run_weights[k], zoo_weights[k]) for k in online)  # the same online weights
    assert sorted(zoo_weights) == sorted(run_weights)
    for key in set(run_weights) - set(online):  # each target network stored as its online network
        assert torch.equal(zoo_weights[key], run_weights[key.replace("q_net_target.", "q_net.", 1)])
    assert slim.stat().st_size < 0.75 * source.stat().st_size  # without Adam's moments and the target's copy
    exp, models = zoo.load_zoo(f"{board.stem}/idqn/s1", shelf)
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
        zoo.load_zoo(f"{board.stem}/idqn/s7", shelf)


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


def test_zoo_evaluate_is_evaluate_on_the_named_zoo_run(board, tmp_path, capsys):
    shelf = tmp_path / "zoo"
    assert zoo.main(["add", str(board), "idqn", "--runs", *_runs(board), "--zoo", str(shelf), "--no-frame"]) == 0
    assert not (shelf / board.stem / "idqn" / "frame.png").exists()
    capsys.readouterr()
    assert zoo.main(["evaluate", "--zoo", str(shelf), f"{board.stem}/idqn/s1", "--episodes", "2", "--force"]) == 0
    rows = pd.read_csv(board)
    summary = yaml.safe_load(
        (shelf / board.stem / "idqn" / "s1" / "eval" / "seed1__ep2" / "eval_summary.yaml").read_text()
    )
    assert round(summary["summary"]["joint"]["score"], 6) == pytest.approx(rows.loc[rows["seed"] == 1, "score"].iloc[0])
    assert zoo.zoo_run(f"{board.stem}/idqn", shelf).name == "s0"  # without a seed: the lowest
    for bad in ("idqn", f"{board.stem}/idqn/seven", "a/b/c/d"):
        assert zoo.main(["evaluate", "--zoo", str(shelf), bad]) == 2
        err = capsys.readouterr().err.strip()
        assert "expected BOARD/ALGO or BOARD/ALGO/s<seed>" in err and len(err.splitlines()) == 1
    card = shelf / board.stem / "idqn" / "README.md"
    written = card.read_text()
    card.write_text("stale")
    assert zoo.main(["cards", "--zoo", str(shelf), "--leaderboards", str(board.parent)]) == 0
    assert card.read_text() == written  # the card is made from the board and the zoo runs alone
    assert zoo.main(["evaluate", "--zoo", str(shelf), f"{board.stem}/ippo"]) == 2
    assert f"the zoo has no {board.stem}/ippo (it has {board.stem}/idqn" in capsys.readouterr().err


#: The committed zoo's entries, (board, algo).
COMMITTED = zoo._entries(zoo.ZOO_DIR)


def _tracked_bytes(folder: Path) -> int:
    listed = subprocess.run(["git", "ls-files", "-z", str(folder)], cwd=PROJECT_ROOT, capture_output=True, check=True)
    return sum((PROJECT_ROOT / name).stat().st_size for name in listed.stdout.decode().split("\0") if name)


def test_the_zoo_holds_agents_and_stays_small():
    assert COMMITTED, "the zoo holds no entry"
    assert _tracked_bytes(zoo.ZOO_DIR) <= zoo.ZOO_LIMIT_BYTES == 25 * 2**20
    assert zoo.zoo_bytes(zoo.ZOO_DIR) >= _tracked_bytes(zoo.ZOO_DIR)  # what add counts holds what git holds


@pytest.mark.parametrize("entry", COMMITTED, ids=["/".join(e) for e in COMMITTED])
def test_a_committed_zoo_entry_is_its_board_rows_run_and_drives(entry, tmp_path):
    board_name, algo = entry
    board_path = PROJECT_ROOT / "leaderboards" / f"{board_name}.csv"
    board = read_leaderboard(board_path)
    rows = board[board["algo"] == algo]
    runs = zoo.zoo_runs(board_name, algo)
    card = (zoo.ZOO_DIR / board_name / algo / "README.md").read_text()
    assert card == zoo.model_card(board_path, algo, rows, runs, board), "stale card: python -m ind_sb3.zoo cards"
    assert zoo.row_runs(board, algo, [str(run) for run in runs.values()], minimum=1) == runs  # the row's runs
    for seed, run in runs.items():
        zoo._check_is_the_rows_run(run, rows[rows["seed"] == seed].iloc[-1])  # its evaluation gives the row's score
    copy = shutil.copytree(runs[min(runs)], tmp_path / "run")
    exp, models = zoo.load_zoo(f"{board_name}/{algo}")
    _, summary = evaluate_run_dir(copy, episodes=2)
    assert sorted(models) == sorted(set(summary) - {"joint"}) and len(models) == len(exp.algo)
    assert summary["joint"]["episodes"] == 2


def test_the_zoo_stores_each_target_network_as_its_online_network():
    def saved(state: dict[str, torch.Tensor]) -> bytes:
        buffer = io.BytesIO()
        torch.save(state, buffer)
        return buffer.getvalue()

    gen = torch.Generator().manual_seed(0)
    state = {
        "critic.qf0.0.weight": torch.randn(64, 64, generator=gen),
        "critic_target.qf0.0.weight": torch.randn(64, 64, generator=gen),
        "quantile_net.head.weight": torch.randn(64, 64, generator=gen),
        "quantile_net_target.head.weight": torch.randn(64, 64, generator=gen),
        "actor_target.mu.weight": torch.randn(8, 8, generator=gen),  # no online counterpart: kept
        "actor.mu.weight": torch.randn(4, 8, generator=gen),  # another shape than the target's: kept
    }
    data = saved(state)
    slim = _state(zoo._slim_member(zoo.POLICY_MEMBER, data))
    assert sorted(slim) == sorted(state)
    assert torch.equal(slim["critic_target.qf0.0.weight"], state["critic.qf0.0.weight"])
    assert torch.equal(slim["quantile_net_target.head.weight"], state["quantile_net.head.weight"])
    for kept in ("critic.qf0.0.weight", "quantile_net.head.weight", "actor_target.mu.weight", "actor.mu.weight"):
        assert torch.equal(slim[kept], state[kept])
    assert len(zoo._slim_member(zoo.POLICY_MEMBER, data)) < 0.75 * len(data)  # one copy of each shared weight
    assert zoo._slim_member("data", b"{}") == b"{}"  # other members as they are


def test_an_add_that_would_take_the_zoo_over_its_limit_changes_nothing(board, tmp_path, capsys):
    shelf = tmp_path / "zoo"
    assert zoo.main(["add", str(board), "idqn", "--runs", _runs(board)[0], "--zoo", str(shelf), "--no-frame"]) == 0
    held = zoo.zoo_bytes(shelf)
    files = sorted(p.relative_to(shelf) for p in shelf.rglob("*"))
    (shelf / board.stem / "idqn" / "s0" / "eval" / "seed0__ep7__partners-idm").mkdir()  # git ignores it: not counted
    (shelf / board.stem / "idqn" / "s0" / "eval" / "seed0__ep7__partners-idm" / "eval.csv").write_text("x" * 999)
    assert zoo.zoo_bytes(shelf) == held
    with pytest.raises(zoo.ConfigError, match=r"the zoo would hold [0-9.]+ MB, over its [0-9.]+ MB limit") as info:
        zoo.add_to_zoo(board, "idqn", _runs(board), shelf, force=True, frame=False, limit=held + 1)
    assert "\n" not in str(info.value) and "add fewer seeds" in str(info.value)
    files.append(Path(board.stem, "idqn", "s0", "eval", "seed0__ep7__partners-idm"))
    files.append(Path(board.stem, "idqn", "s0", "eval", "seed0__ep7__partners-idm", "eval.csv"))
    assert sorted(p.relative_to(shelf) for p in shelf.rglob("*")) == sorted(files)  # no seed 1, no temporary folder
    assert zoo.zoo_bytes(shelf) == held
