"""Held-out learning curves: evaluations during training change nothing in it, and survive a kill and a resume."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd
import pytest
import yaml

from ind_sb3.config import evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.evaluation.heldout import CURVE_EVAL_SEED, CurveSettings, HeldOutCurve, default_eval_every
from ind_sb3.evaluation.loop import evaluate_policy
from ind_sb3.evaluation.runs import load_run
from ind_sb3.experiment import experiment_record, load_experiment
from ind_sb3.learners.checkpoint import latest_checkpoint, read_run_record
from ind_sb3.learners.training import train, train_into
from ind_sb3.results.metrics import EVALUATION_COLUMNS, EpisodeRecord
from ind_sb3.results.run_folder import RunFolder
from ind_sb3.run import main
from ind_sb3.tuning.settings import TUNING_EVAL_SEED

from .helpers import Kill, checkpoint_experiment, same_weights

pytestmark = pytest.mark.usefixtures("one_torch_thread")


class Rows:
    """An in-memory evaluation sink: (train_episodes, record) pairs."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, EpisodeRecord]] = []

    def append_evaluations(self, train_episodes: int, records: Iterable[EpisodeRecord]) -> None:
        self.rows.extend((train_episodes, r) for r in records)

    def keep_evaluations_upto(self, train_episodes: int) -> list[int]:
        self.rows = [(n, r) for n, r in self.rows if n <= train_episodes]
        return sorted({n for n, _ in self.rows})

    def points(self) -> list[int]:
        return sorted({n for n, _ in self.rows})


def test_curve_scenes_are_neither_the_benchmarks_nor_the_tunings() -> None:
    scenes = set(evaluation_seeds(CURVE_EVAL_SEED, 100))
    assert scenes.isdisjoint(evaluation_seeds(TUNING_EVAL_SEED, 10_000))
    for cell_seed in (0, 1, 2, 997):
        assert scenes.isdisjoint(evaluation_seeds(cell_seed, 10_000))


def test_evaluations_do_not_change_independent_training() -> None:
    plain = train(checkpoint_experiment(episodes=6))
    rows = Rows()
    exp = checkpoint_experiment(episodes=6)
    evaluated = train(exp, evaluations=HeldOutCurve(exp, every=2, sink=rows, episodes=3))

    assert [r.__dict__ for r in evaluated.records] == [r.__dict__ for r in plain.records]
    for agent, model in plain.models.items():
        assert evaluated.models[agent].num_timesteps == model.num_timesteps
        assert same_weights(evaluated.models[agent], model), agent
    assert rows.points() == [0, 2, 4, 6]  # untrained, every 2 episodes, the end of the budget
    at_zero = [r for n, r in rows.rows if n == 0]
    assert [(r.episode, r.agent) for r in at_zero] == [(e, f"agent_{i}") for e in range(3) for i in range(3)]
    assert {r.seed for r in at_zero} == set(evaluation_seeds(CURVE_EVAL_SEED, 3))
    assert [r.algo for r in at_zero[:3]] == ["dqn", "ppo", "dqn"]


@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_evaluations_do_not_change_parameter_sharing_training(algo: str) -> None:
    plain = train(checkpoint_experiment(algo=algo, episodes=5), shared=True)
    rows = Rows()
    exp = checkpoint_experiment(algo=algo, episodes=5)
    evaluated = train(exp, shared=True, evaluations=HeldOutCurve(exp, every=2, sink=rows, episodes=2))
    assert evaluated.records == plain.records
    assert same_weights(evaluated.models["agent_0"], plain.models["agent_0"])
    assert rows.points() == [0, 2, 4, 5]
    assert {r.algo for _, r in rows.rows} == {algo}  # the shared model's, whatever exp.algo says


def _final_models_on_the_curve_scenes(run_dir: Path, episodes: int) -> list[dict]:
    exp, policy = load_run(run_dir)
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    algos = dict(zip(env.possible_agents, exp.algo, strict=True))
    records = evaluate_policy(policy, env, evaluation_seeds(CURVE_EVAL_SEED, episodes), algos=algos).records
    env.close()
    return [r.__dict__ for r in records]


def _curve(run_dir: Path) -> pd.DataFrame:
    return pd.read_csv(run_dir / "evaluations.csv")


@pytest.mark.parametrize("budget", [{"episodes": 5}, {"timesteps": 40}], ids=["episodes", "timesteps"])
def test_the_last_point_is_the_saved_models_and_every_row_is_unique(tmp_path: Path, budget: dict) -> None:
    data = {k: v for k, v in experiment_record(checkpoint_experiment()).items() if k != "agents"}
    exp = load_experiment(base={**data, "episodes": None, "timesteps": None, **budget})
    folder = RunFolder(tmp_path, "run")
    result, _ = train_into(folder, exp, [], curve=CurveSettings(every=1, episodes=2), checkpoint_every=0)
    curve = _curve(folder.path)
    assert tuple(curve.columns) == EVALUATION_COLUMNS
    assert not curve.duplicated(["train_episodes", "episode", "agent"]).any()
    assert sorted(curve["train_episodes"].unique()) == list(range(result.progress.episodes + 1))
    last = curve[curve["train_episodes"] == result.progress.episodes].drop(columns="train_episodes")
    last = last.fillna({"crash_with": "", "crash_side": ""})  # an empty cell reads back as NaN
    final = pd.DataFrame(_final_models_on_the_curve_scenes(folder.path, 2))
    pd.testing.assert_frame_equal(last.reset_index(drop=True), final, check_dtype=False)


def test_a_resumed_run_writes_the_uninterrupted_runs_evaluations(tmp_path: Path, monkeypatch) -> None:
    """Killed after episode 4 (its evaluation written), resumed from the checkpoint at 3: the same file."""
    settings = {"curve": CurveSettings(every=2, episodes=2), "checkpoint_every": 3}
    reference = RunFolder(tmp_path, "reference")
    train_into(reference, checkpoint_experiment(episodes=8), [], **settings)

    def stop_after_four(records: list, progress) -> None:
        if progress.episodes == 4:
            raise Kill

    killed = RunFolder(tmp_path, "killed")
    first, _ = train_into(killed, checkpoint_experiment(episodes=8), [], on_episode=stop_after_four, **settings)
    assert first.interrupted
    assert sorted(_curve(killed.path)["train_episodes"].unique()) == [0, 2, 4]
    assert latest_checkpoint(killed.path).name == "episode_000003"  # type: ignore[union-attr]

    evaluated_again: list[int] = []
    original = HeldOutCurve._point

    def spy(self: HeldOutCurve, train_episodes: int) -> None:
        if train_episodes not in self.done:
            evaluated_again.append(train_episodes)
        original(self, train_episodes)

    monkeypatch.setattr(HeldOutCurve, "_point", spy)
    train_into(RunFolder.reopen(killed.path), checkpoint_experiment(episodes=8), [], resume=True, **settings)
    assert evaluated_again == [4, 6, 8]  # not the untrained point again
    pd.testing.assert_frame_equal(_curve(killed.path), _curve(reference.path))
    pd.testing.assert_frame_equal(
        pd.read_csv(killed.path / "episodes.csv"), pd.read_csv(reference.path / "episodes.csv")
    )


def test_a_run_resumed_without_a_checkpoint_keeps_its_untrained_point(tmp_path: Path) -> None:
    folder = RunFolder(tmp_path, "run")
    (folder.path / "evaluations.csv").write_text(  # a folder from before the success column: its own format
        ",".join(EVALUATION_COLUMNS[: EVALUATION_COLUMNS.index("success")])
        + "\n0,0,agent_0,dqn,1.5,3,False,False,True,20.0,60.0,0.5,1\n"
        "2,0,agent_0,dqn,2.5,3,False,False,True,20.0,60.0,0.5,1\n2,1,agent_0,dq"  # a torn last line
    )
    assert folder.keep_evaluations_upto(0) == [0]
    assert _curve(folder.path)["score"].tolist() == [1.5]


def test_run_command_writes_the_curve_and_a_resume_continues_its_settings(tmp_path: Path, capsys) -> None:
    tiny = ["--set", "env.vehicles_count=5", "--set", "env.duration=5", "--set", "dqn.learning_starts=5"]
    args = ["--agents", "2", "--episodes", "3", "--out", str(tmp_path), "--no-progress", *tiny]
    assert main([*args, "--eval-every", "2", "--curve-episodes", "2"]) == 0
    (run_dir,) = tmp_path.iterdir()
    curve = _curve(run_dir)
    assert sorted(curve["train_episodes"].unique()) == [0, 2, 3]
    assert len(curve) == 3 * 2 * 2  # points x scenes x agents
    record = read_run_record(run_dir)
    assert record is not None and (record["eval_every"], record["curve_episodes"]) == (2, 2)
    assert "--eval-every 2" in (run_dir / "command.txt").read_text()

    assert main([*args, "--eval-every", "-1"]) == 2
    assert "--eval-every must be an integer >= 0" in capsys.readouterr().err
    assert main([*args, "--curve-episodes", "0"]) == 2
    assert "--curve-episodes must be an integer >= 1" in capsys.readouterr().err


def test_benchmark_default_is_about_ten_points() -> None:
    assert default_eval_every(1000, None, 40) == 100
    assert default_eval_every(5, None, 40) == 1
    assert default_eval_every(None, 4000, 40) == 10


def test_a_resume_uses_the_recorded_curve_settings(tmp_path: Path) -> None:
    exp = checkpoint_experiment(episodes=6)
    folder = RunFolder(tmp_path, "run")

    def stop_after_four(records: list, progress) -> None:
        if progress.episodes == 4:
            raise Kill

    train_into(folder, exp, [], on_episode=stop_after_four, curve=CurveSettings(3, 1), checkpoint_every=2)
    run_yaml = yaml.safe_load((folder.path / "checkpoints" / "run.yaml").read_text())
    assert (run_yaml["eval_every"], run_yaml["curve_episodes"]) == (3, 1)
    assert main(["--resume", str(folder.path), "--no-progress"]) == 0
    curve = _curve(folder.path)
    assert sorted(curve["train_episodes"].unique()) == [0, 3, 6]
    assert len(curve) == 3 * 1 * 3
