"""Cross-play and mixed autonomy: a run's agents beside another run's, or beside baselines, and the cross-play
matrix of a board row's seeds."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from ind_sb3 import crossplay
from ind_sb3.config import evaluation_seeds
from ind_sb3.evaluate import main as evaluate_main
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.partners import evaluate_with_partners, parse_partners, partners_tag
from ind_sb3.evaluation.runs import evaluate_run_dir, evaluation_env, load_run
from ind_sb3.run import main as run_main

from .helpers import tiny_board

RECORD_COLUMNS = ["episode", "agent", "algo", "score", "length", "crashed", "mean_speed", "distance", "seed"]
EPISODES, SEED = 3, 7


def _train(out: Path, seed: int, *extra: str) -> Path:
    args = ["--episodes", "1", "--out", str(out), "--seed", str(seed), "--set", "env.duration=4", "--no-progress"]
    assert run_main([*args, *extra]) == 0
    (run,) = [p for p in out.iterdir() if p.is_dir() and f"__s{seed}__" in p.name]
    return run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two runs of the default experiment (different seeds: different untrained weights), and one that observes
    fewer vehicles."""
    root = tmp_path_factory.mktemp("crossplay")
    a, b = _train(root / "a", 0), _train(root / "b", 1)
    narrow = _train(root / "narrow", 2, "--set", "env.observation.vehicles_count=3")
    return a, b, narrow


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


def _records(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[RECORD_COLUMNS].sort_values(["episode", "agent"]).reset_index(drop=True)


def test_a_run_beside_itself_is_its_own_evaluation_cell_by_cell(runs, tmp_path):
    run = shutil.copytree(runs[0], tmp_path / "run")
    plain, summary = evaluate_run_dir(run, EPISODES, SEED)
    frame, document, out = evaluate_with_partners(run, str(run), episodes=EPISODES, seed=SEED)
    assert out.parent == plain.out_dir.parent and out != plain.out_dir  # a folder of its own, never the plain one
    own = _records(plain.frame())
    for agent in ("agent_0", "agent_1", "agent_2"):
        pass_rows = frame[frame["evaluated"] == agent]
        pd.testing.assert_frame_equal(_records(pass_rows), own)
        assert summary[agent] == document["summary"][agent] == document["passes"][agent][agent]
        assert set(pass_rows.loc[pass_rows["agent"] == agent, "driver"]) == {"evaluated"}
    for key, value in summary["joint"].items():
        assert document["summary"]["joint"][key] == pytest.approx(value, rel=1e-12)
    written = yaml.safe_load((out / "eval_summary.yaml").read_text())
    assert written["partners"]["spec"] == str(run) and written["partners"]["evaluated"] == list(summary)[:3]
    assert "partners" not in yaml.safe_load((plain.out_dir / "eval_summary.yaml").read_text())
    assert len(pd.read_csv(out / "eval.csv")) == 3 * EPISODES * 3


def test_another_runs_agents_drive_the_other_slots_and_its_folder_is_untouched(runs):
    a, b, _ = runs
    before = _snapshot(b)
    frame, document, out = evaluate_with_partners(a, str(b), agents=["agent_1"], episodes=EPISODES, seed=SEED)
    assert _snapshot(b) == before and out.is_relative_to(a)
    assert document["partners"]["slots"]["agent_1"] == {
        "agent_1": "evaluated",
        "agent_0": f"{b}:agent_0",
        "agent_2": f"{b}:agent_2",
    }
    # The same team built by hand: a's agent_1 and b's agents 0 and 2, on the same scenes.
    _, own = load_run(a)
    _, theirs = load_run(b)
    models = {**theirs.models, "agent_1": own.models["agent_1"]}
    env, _ = evaluation_env(load_run(a)[0])
    reference = evaluate_policy(type(own)(models, "by hand"), env, evaluation_seeds(SEED, EPISODES))
    pd.testing.assert_frame_equal(
        _records(frame).drop(columns="algo"), _records(reference.frame()).drop(columns="algo")
    )
    plain = evaluate_with_partners(a, str(a), agents=["agent_1"], episodes=EPISODES, seed=SEED)[0]
    assert not _records(plain).equals(_records(frame))  # other partners, other episodes: the seeds differ


def test_an_idle_partner_drives_its_slots_with_idle(runs, monkeypatch):
    a = runs[0]
    seen: list[dict] = []
    original = evaluate_policy

    def spy(policy, env, seeds, **kwargs):
        inner = policy.act

        def act(env_, obs):
            actions = inner(env_, obs)
            seen.append(dict(actions))
            return actions

        policy.act = act
        return original(policy, env, seeds, **kwargs)

    monkeypatch.setattr("ind_sb3.evaluation.partners.evaluate_policy", spy)
    frame, _, _ = evaluate_with_partners(a, "idle", agents=["agent_0"], episodes=EPISODES, seed=SEED)
    env, _ = evaluation_env(load_run(a)[0])
    idle = env.scenario.idle_action()
    assert seen and all(actions.get(a_, idle) == idle for actions in seen for a_ in ("agent_1", "agent_2"))
    assert set(frame.loc[frame["agent"] != "agent_0", "algo"]) == {"idle"}


def test_idm_partners_replace_their_slots_only_and_equal_a_hand_built_mixed_road(runs):
    a = runs[0]
    frame, _, _ = evaluate_with_partners(a, "idm", agents=["agent_2"], episodes=EPISODES, seed=SEED)
    exp, own = load_run(a)
    env, _ = evaluation_env(exp)

    class HandMixed:
        name = "hand"

        def reset(self, env_):
            env_.replace_controlled_vehicles(agents=["agent_0", "agent_1"])
            kinds = [type(v).__name__ for v in env_.core.controlled_vehicles]
            assert kinds[:2] == ["IDMVehicle", "IDMVehicle"] and kinds[2] != "IDMVehicle"

        def act(self, env_, obs):
            actions = dict.fromkeys(obs, env_.scenario.idle_action())
            if "agent_2" in obs:
                action, _ = own.models["agent_2"].predict(obs["agent_2"][None], deterministic=True)
                actions["agent_2"] = int(np.asarray(action).reshape(-1)[0])
            return actions

    reference = evaluate_policy(HandMixed(), env, evaluation_seeds(SEED, EPISODES))
    pd.testing.assert_frame_equal(
        _records(frame).drop(columns="algo"), _records(reference.frame()).drop(columns="algo")
    )
    assert set(frame.loc[frame["agent"] != "agent_2", "algo"]) == {"idm"}


def test_partners_that_observe_differently_are_refused_in_one_line(runs, tmp_path, capsys):
    a, narrow = shutil.copytree(runs[0], tmp_path / "a"), runs[2]
    before = _snapshot(a)
    code = evaluate_main([str(a), "--partners", str(narrow), "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "observation" in err and "vehicles_count" in err and "Traceback" not in err
    assert _snapshot(a) == before


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--partners", "nobody"], "neither a run folder nor a baseline"),
        (["--partners", "idm,idle,idm"], "names 3 partners for 2 other slots"),
        (["--partners", "idm,"], "empty entry"),
        (["--partners", "idm", "--agents", "agent_9"], "unknown agent agent_9"),
        (["--agents", "agent_0"], "give --partners"),
    ],
)
def test_bad_partner_specs_get_one_line(runs, extra, message, capsys):
    assert evaluate_main([str(runs[0]), "--episodes", "1", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_partner_evaluation_is_not_replaced_and_other_partners_get_other_folders(runs, tmp_path, capsys):
    a, b, _ = (shutil.copytree(r, tmp_path / r.name) for r in runs)
    args = [str(a), "--agents", "agent_0", "--episodes", "1", "--seed", "3"]
    assert evaluate_main([*args, "--partners", str(b)]) == 0
    assert evaluate_main([*args, "--partners", str(b)]) == 2 and "--force" in capsys.readouterr().err
    assert evaluate_main([*args, "--partners", f"{b}:agent_0"]) == 0  # agent_0 of b in both other slots
    assert evaluate_main([*args, "--partners", "idm"]) == 0
    folders = sorted(p.name for p in (a / "eval").glob("seed3__*"))
    assert len(folders) == 3 and all(n.startswith("seed3__ep1__partners-") and "__agents-agent_0" in n for n in folders)
    summary = yaml.safe_load((a / "eval" / folders[0] / "eval_summary.yaml").read_text())
    assert set(summary["summary"]) == {"agent_0", "joint"}


def test_partner_tags_tell_folders_of_one_name_apart(tmp_path):
    one, two = tmp_path / "x" / "run", tmp_path / "y" / "run"
    one.mkdir(parents=True)
    two.mkdir(parents=True)
    agents = ["agent_0", "agent_1"]
    assert partners_tag(parse_partners(str(one)), agents, agents) != partners_tag(
        parse_partners(str(two)), agents, agents
    )
    assert partners_tag(parse_partners("idm"), agents, agents) == "__partners-idm"


# ---- the crossplay command on a board ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return tiny_board(tmp_path_factory.mktemp("board"))


def test_crossplay_matrix_diagonal_is_self_play_and_the_summary_holds(board, capsys):
    out = board.parent / "cp"
    code = crossplay.main([str(board), "idqn", "--episodes", "2", "--partners", "idm", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    cells = pd.read_csv(out.with_name("cp.csv"))
    assert len(cells) == 3 * 3 + 3 and set(cells["kind"]) == {"self", "cross", "baseline"}
    rows = pd.read_csv(board)
    for _, row in rows.iterrows():  # the diagonal is each run's own evaluation (seed 0's scenes for all)
        self_play = cells[(cells["evaluated_seed"] == row["seed"]) & (cells["kind"] == "self")].iloc[0]
        run = Path(row["run_dir"])
        plain = yaml.safe_load((run / "eval" / "seed0__ep2" / "eval_summary.yaml").read_text())
        assert self_play["score"] == pytest.approx(plain["summary"]["joint"]["score"])
        if row["seed"] == 0:  # the board row of seed 0 was evaluated on these scenes
            assert self_play["score"] == pytest.approx(row["score"])
    summary = yaml.safe_load(out.with_name("cp.yaml").read_text())
    diag = cells[cells["kind"] == "self"].sort_values("evaluated_seed")["score"].to_numpy()
    cross = cells[cells["kind"] == "cross"].groupby("evaluated_seed")["score"].mean().sort_index().to_numpy()
    assert summary["score"]["self_play"][0] == pytest.approx(diag.mean())
    assert summary["score"]["gap"][0] == pytest.approx((diag - cross).mean())
    low, high = summary["score"]["gap"][1:]
    assert low <= summary["score"]["gap"][0] <= high
    assert "with_idm" in summary["crash_rate"] and out.with_name("cp.png").stat().st_size > 0
    # A second call reads every cell from the run folders and refuses to replace the outputs.
    assert crossplay.main([str(board), "idqn", "--episodes", "2", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (
        crossplay.main([str(board), "idqn", "--episodes", "2", "--partners", "idm", "--out", str(out), "--force"]) == 0
    )
    assert pd.read_csv(out.with_name("cp.csv")).equals(cells)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nope"], "'nope' is not on"),
        (["idqn", "--partners", "bob"], "--partners takes baselines"),
        (["idqn", "--episodes", "0"], "--episodes must be"),
    ],
)
def test_crossplay_errors_are_one_line(board, args, message, capsys):
    assert crossplay.main([str(board), *args, "--out", str(board.parent / "never")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_crossplay_without_run_folders_says_how_to_get_them(board, tmp_path, capsys):
    moved = tmp_path / "board.csv"
    frame = pd.read_csv(board)
    frame["run_dir"] = "runs/gone/" + frame["seed"].astype(str)
    frame.to_csv(moved, index=False)
    assert crossplay.main([str(moved), "idqn"]) == 2
    err = capsys.readouterr().err
    assert "no run folder on this machine" in err and "--runs" in err


def test_crossplay_goes_on_with_the_seeds_that_have_folders_and_names_the_others(board, tmp_path, capsys):
    moved = tmp_path / "board.csv"
    frame = pd.read_csv(board)
    frame.loc[frame["seed"] == 0, "run_dir"] = "runs/gone/0"  # e.g. a fresh clone: the zoo has seeds 1 and 2
    frame.to_csv(moved, index=False)
    out = tmp_path / "cp"
    assert crossplay.main([str(moved), "idqn", "--episodes", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "no run folder on this machine for idqn seed(s) 0" in err and "seeds 1, 2 go on" in err
    cells = pd.read_csv(out.with_name("cp.csv"))
    assert sorted(set(cells["evaluated_seed"])) == [1, 2] and set(cells["eval_seed"]) == {1}
    frame.loc[frame["seed"] == 1, "run_dir"] = "runs/gone/1"  # one seed left: no cross-play
    frame.to_csv(moved, index=False)
    assert crossplay.main([str(moved), "idqn", "--out", str(tmp_path / "cp2")]) == 2
    err = capsys.readouterr().err
    assert "seed(s) 0, 1" in err and "give --runs" in err and len(err.strip().splitlines()) == 1


def test_the_readme_block_shows_the_boards_crossplay_summaries(board, tmp_path):
    from ind_sb3.results.readme import update

    boards = tmp_path / "leaderboards"
    boards.mkdir()
    shutil.copy(board, boards / "tiny.csv")
    frame = pd.read_csv(boards / "tiny.csv")
    frame["eval_episodes"] = 100  # stands for the experiment's own board
    frame.to_csv(boards / "tiny.csv", index=False)
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- board:tiny:crossplay -->\n<!-- /board -->\n")
    text, _, _ = update(readme, boards, reps=100)
    assert "No cross-play on this board yet" in text
    runs = [str(Path(r)) for r in frame["run_dir"]]
    args = [str(boards / "tiny.csv"), "idqn", "--runs", *runs, "--episodes", "2", "--partners", "idm"]
    assert crossplay.main(args) == 0
    assert not (boards / "crossplay" / "tiny__idqn.yaml").exists()  # 2 episodes: a file of its own
    (boards / "crossplay" / "tiny__idqn__eval2.yaml").rename(boards / "crossplay" / "tiny__idqn.yaml")
    (boards / "crossplay" / "tiny__idqn__eval2.png").rename(boards / "crossplay" / "tiny__idqn.png")
    text, changed, _ = update(readme, boards, reps=100)
    summary = yaml.safe_load((boards / "crossplay" / "tiny__idqn.yaml").read_text())
    gap = summary["score"]["gap"]
    assert changed == ["board:tiny:crossplay"] and f"{gap[0]:.1f} [{gap[1]:.1f}, {gap[2]:.1f}]" in text
    assert "beside idm" in text and "](leaderboards/crossplay/tiny__idqn.png)" in text
