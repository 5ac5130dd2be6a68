"""``python -m ind_sb3.tune`` on the embedded journal storage: outputs, resume, pruning, NaN, bad input."""

from __future__ import annotations

import math
import shlex
import socket
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
import pytest
import yaml
from optuna.trial import TrialState

from ind_sb3 import tune
from ind_sb3.experiment import agent_settings, load_experiment
from ind_sb3.features import EXTRACTOR_DEFAULTS
from ind_sb3.learners.agents import DEFAULT_HYPERPARAMS, validate_hyperparams
from ind_sb3.learners.algorithms import ALGORITHMS, spaces
from ind_sb3.learners.coordinator import live_learners
from ind_sb3.tuning import objective
from ind_sb3.tuning.report import export_origin, study_holds
from ind_sb3.tuning.settings import TuneSettings
from ind_sb3.tuning.storage import rdb_url
from ind_sb3.tuning.study import budget_warning, evaluation_points

from .helpers import PROJECT_ROOT, run_together

TINY_EXPERIMENT: dict[str, Any] = {
    "name": "tiny",
    # highway-fast-v0 keeps the tests fast; the tuning code is the same for every env id.
    "env_id": "highway-fast-v0",
    "env": {"controlled_vehicles": 2, "vehicles_count": 5, "duration": 5, "vehicles_density": 1},
    "algo": "dqn",
    "episodes": 4,
    "seed": 0,
}


def tiny_dqn(trial: spaces.Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """A two-parameter DQN space that learns within a few steps (learning_starts 5, small batches)."""
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 1e-2, log=True),
        "gamma": round(1 - trial.suggest_float("one_minus_gamma", 1e-3, 0.3, log=True), 6),
        "learning_starts": 5,
        "batch_size": 8,
    }
    return hyperparams, {"n_filters": 8, "features_dim": 16}


def tiny_ppo(trial: spaces.Suggester) -> tuple[dict[str, Any], dict[str, Any]]:
    """A PPO space whose rollouts fill within the tiny budget (n_steps 8)."""
    hyperparams = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 1e-2, log=True),
        "n_steps": 8,
        "batch_size": 4,
        "n_epochs": 2,
    }
    return hyperparams, {"n_filters": 8, "features_dim": 16}


@pytest.fixture
def paths(tmp_path: Path) -> dict[str, Path]:
    """The tiny experiment's YAML, and where a test's study, outputs and export go."""
    config = tmp_path / "tiny.yaml"
    config.write_text("# a tiny experiment\n" + yaml.safe_dump(TINY_EXPERIMENT, sort_keys=False))
    return {
        "config": config,
        "storage": tmp_path / "study.log",
        "out": tmp_path / "out",
        "export": tmp_path / "tuned.yaml",
    }


@pytest.fixture
def tiny(paths: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> dict[str, Path]:
    """``paths``, with the tiny search spaces in place of the real ones."""
    dqn_point = {"learning_rate": 1e-3, "one_minus_gamma": 0.2}
    ppo_point = {"learning_rate": 1e-3}
    monkeypatch.setitem(ALGORITHMS, "dqn", replace(ALGORITHMS["dqn"], space=tiny_dqn, default_point=dqn_point))
    monkeypatch.setitem(ALGORITHMS, "ppo", replace(ALGORITHMS["ppo"], space=tiny_ppo, default_point=ppo_point))
    return paths


def tune_args(paths: dict[str, Path], *extra: str, algo: str = "dqn") -> list[str]:
    return [
        "--algo",
        algo,
        "--config",
        str(paths["config"]),
        "--storage",
        str(paths["storage"]),
        "--out",
        str(paths["out"]),
        "--export",
        str(paths["export"]),
        "--eval-episodes",
        "2",
        "--evals",
        "2",
        "--sampler-seed",
        "0",
        *extra,
    ]


def load(paths: dict[str, Path], name: str = "tiny-dqn") -> optuna.Study:
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(paths["storage"])))
    return optuna.load_study(study_name=name, storage=storage)


def finished(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    return study.get_trials(states=(TrialState.COMPLETE, TrialState.PRUNED))


def test_study_end_to_end_outputs_export_and_resume(tiny, capsys):
    args = tune_args(tiny, "--trials", "3")
    assert tune.main(args) == 0
    study = load(tiny)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    # The first trial is the enqueued default point, the others are sampled.
    assert study.trials[0].params == {"learning_rate": 1e-3, "one_minus_gamma": 0.2}
    assert study.trials[0].user_attrs["defaults"] is True
    assert not any("defaults" in t.user_attrs for t in study.trials[1:])
    for trial in study.trials:
        assert sorted(trial.intermediate_values) == [2, 4]  # evaluations at half and all of the 4 episodes
        assert trial.value == trial.user_attrs["scores"][-1] == trial.intermediate_values[4]
        assert trial.user_attrs["train_episodes"] == 4 and trial.user_attrs["wall_time_s"] > 0
        assert 0 <= trial.user_attrs["crash_rate"] <= 1
        assert trial.user_attrs["hyperparams"]["learning_starts"] == 5
        assert trial.user_attrs["hyperparams"]["buffer_size"] == 15_000  # ind_sb3's default, recorded in full
    trials_csv = pd.read_csv(tiny["out"] / "trials.csv")
    assert len(trials_csv) == 3 and {"params_learning_rate", "user_attrs_scores", "state"} <= set(trials_csv)
    assert (tiny["out"] / "history.png").stat().st_size > 0
    assert (tiny["out"] / "importance.png").stat().st_size > 0

    text = tiny["export"].read_text()
    assert text.startswith("# Tuned idqn hyperparameters") and "tiny-dqn" in text and "--trials 3" in text
    exp = load_experiment(tiny["export"])
    best = study.best_trial
    assert exp.tag == "tuned" and exp.algo == ["dqn", "dqn"] and exp.episodes == 4
    assert exp.hyperparams == {"dqn": best.user_attrs["hyperparams"]}
    assert exp.extractor == best.user_attrs["extractor"] and exp.extractor["n_filters"] == 8
    assert exp.env["vehicles_count"] == 5 and exp.env_id == "highway-fast-v0"

    # The exported experiment trains as is.
    from ind_sb3.run import main as run_main

    assert (
        run_main(
            [
                "--config",
                str(tiny["export"]),
                "--episodes",
                "1",
                "--out",
                str(tiny["out"] / "runs"),
                "--no-progress",
            ]
        )
        == 0
    )

    # Same command again: the budget is the study's total, so nothing runs.
    capsys.readouterr()
    assert tune.main(args) == 0
    assert len(load(tiny).trials) == 3
    assert "3 of 3 trials" in capsys.readouterr().err
    # A larger budget continues the study.
    assert tune.main(tune_args(tiny, "--trials", "4")) == 0
    assert [t.number for t in finished(load(tiny))] == [0, 1, 2, 3]
    assert sum("defaults" in t.user_attrs for t in load(tiny).trials) == 1  # enqueued once, not per run


def test_worker_processes_share_the_journal_study_and_its_budget(paths):
    # A spawned worker would not see a monkeypatched space: this test runs the real DQN space.
    assert tune.main(tune_args(paths, "--trials", "3", "--workers", "2")) == 0
    trials = load(paths).trials
    assert [t.number for t in trials] == [0, 1, 2]
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 3
    assert "buffer_size" in trials[0].params  # the real space
    assert pd.read_csv(paths["out"] / "trials.csv")["number"].tolist() == [0, 1, 2]


def test_resume_with_other_settings_is_refused(tiny, capsys):
    assert tune.main(tune_args(tiny, "--trials", "1")) == 0
    capsys.readouterr()
    assert tune.main(tune_args(tiny, "--trials", "2", "--episodes", "6")) == 2
    err = capsys.readouterr().err
    assert err == (
        "error: study 'tiny-dqn' was created with episodes=4, this command has episodes=6: resume it with "
        "--episodes 4, or start a new study with --study tiny-dqn-ep6\n"
    )
    assert len(load(tiny).trials) == 1
    # Every setting that differs is named, with the flag that resumes it.
    assert tune.main(tune_args(tiny, "--trials", "2", "--timesteps", "30", "--seed", "3")) == 2
    err = capsys.readouterr().err
    assert "created with episodes=4, timesteps=None, seed=1000, this command has episodes=None, timesteps=30" in err
    resume = "resume it with --episodes 4 --seed 1000, or start a new study with --study tiny-dqn-ts30-seed3\n"
    assert err.endswith(resume)
    # The suggested name starts a study of its own.
    assert tune.main(tune_args(tiny, "--trials", "1", "--episodes", "6", "--study", "tiny-dqn-ep6")) == 0
    assert len(load(tiny, "tiny-dqn-ep6").trials) == 1


def test_copy_to_the_studys_own_journal_or_a_file_that_is_no_journal_is_refused(tiny, capsys):
    assert tune.main(tune_args(tiny, "--trials", "1", "--copy-to", str(tiny["storage"]))) == 2
    assert "is the study's own storage: give another file" in capsys.readouterr().err
    garbage = tiny["out"].parent / "notes.log"
    garbage.write_text("# not a journal\n")
    assert tune.main(tune_args(tiny, "--trials", "1", "--copy-to", str(garbage))) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --copy-to {str(garbage)!r} holds no study, not only study") and err.count("\n") == 1
    assert garbage.read_text() == "# not a journal\n"
    assert not tiny["storage"].exists()  # refused before the study was opened


def test_pruned_trials_stop_training_early(tiny, monkeypatch):
    calls: list[int] = []

    def decreasing(policy, env, seeds, algos):
        calls.append(len(calls))
        return {"joint": {"score": 100.0 - len(calls), "crash_rate": 0.0}}

    monkeypatch.setattr(objective, "evaluate_models", decreasing)
    assert tune.main(tune_args(tiny, "--trials", "3", "--pruner", "median", "--startup-trials", "1")) == 0
    trials = load(tiny).trials
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.PRUNED, TrialState.PRUNED]
    # Trial 0 reported 99 then 98; the later ones report less at episode 2, below the median: pruned there.
    for trial in trials[1:]:
        assert list(trial.intermediate_values) == [2]
        assert trial.user_attrs["train_episodes"] == 2 < TINY_EXPERIMENT["episodes"]
        assert trial.user_attrs["pruned_reason"] == "median pruner at step 2"
    assert len(calls) == 2 + 1 + 1
    assert live_learners() == 0  # the coordinator ended every model's learn()


def test_hyperband_prunes_at_its_rungs_up_to_the_full_budget(tiny, monkeypatch):
    scores = iter(range(1000, 0, -1))  # every evaluation scores below all earlier ones

    monkeypatch.setattr(
        objective, "evaluate_models", lambda *args: {"joint": {"score": float(next(scores)), "crash_rate": 0.0}}
    )
    assert tune.main(tune_args(tiny, "--trials", "4", "--pruner", "hyperband", "--episodes", "8", "--evals", "4")) == 0
    trials = load(tiny).trials
    points = [2, 4, 6, 8]  # --evals 4 of an 8-episode budget
    assert all(list(t.intermediate_values) == points[: len(t.intermediate_values)] for t in trials)
    assert trials[0].state == TrialState.COMPLETE  # the first trial of a bracket has no one to lose against
    # Two brackets (rungs from episode 2 and from episode 6, up to the budget of 8): with 4 trials one bracket
    # holds a later, worse trial, which is pruned at a rung before the full budget.
    pruned = [t for t in trials if t.state == TrialState.PRUNED]
    assert pruned
    for trial in pruned:
        assert trial.user_attrs["pruned_reason"] in {"hyperband pruner at step 2", "hyperband pruner at step 6"}
        assert trial.user_attrs["train_episodes"] < 8


def test_nan_score_prunes_instead_of_crashing(tiny, monkeypatch, capsys):
    monkeypatch.setattr(objective, "evaluate_models", lambda *args: {"joint": {"score": math.nan, "crash_rate": 0.0}})
    assert tune.main(tune_args(tiny, "--trials", "2")) == 0
    trials = load(tiny).trials
    assert [t.state for t in trials] == [TrialState.PRUNED, TrialState.PRUNED]
    assert trials[0].user_attrs["pruned_reason"] == "non-finite score nan at step 2"
    assert trials[0].user_attrs["train_episodes"] == 2
    assert not tiny["export"].exists()
    assert "nothing exported" in capsys.readouterr().out
    assert live_learners() == 0


@pytest.mark.parametrize("failure", ["raises", "nan_weights"])
def test_diverged_training_prunes(tiny, monkeypatch, failure):
    from stable_baselines3 import DQN

    original = DQN.train

    def diverging_train(self, gradient_steps, batch_size=100):
        if failure == "raises":  # what torch raises when a policy's logits went NaN
            raise ValueError(
                "Expected parameter probs (Tensor of shape (1, 5)) of distribution "
                "Categorical(probs: torch.Size([1, 5])) to satisfy the constraint Simplex(), but "
                "found invalid values:\ntensor([[nan, nan, nan, nan, nan]])"
            )
        original(self, gradient_steps, batch_size)
        for parameter in self.policy.parameters():
            parameter.data.fill_(math.nan)

    monkeypatch.setattr(DQN, "train", diverging_train)
    assert tune.main(tune_args(tiny, "--trials", "1")) == 0
    (trial,) = load(tiny).trials
    assert trial.state == TrialState.PRUNED
    assert trial.user_attrs["pruned_reason"].startswith("diverged: ")
    expected = "invalid values" if failure == "raises" else "non-finite values"
    assert expected in trial.user_attrs["pruned_reason"]
    assert live_learners() == 0


def test_per_agent_ppo_samples_one_set_per_agent(tiny):
    assert tune.main(tune_args(tiny, "--trials", "2", "--per-agent", algo="ppo")) == 0
    study = load(tiny, "tiny-ppo-per-agent")
    trial = study.trials[0]
    assert set(trial.params) == {"agent_0.learning_rate", "agent_1.learning_rate"}
    per_agent = trial.user_attrs["per_agent_hyperparams"]
    assert per_agent["agent_0"]["learning_rate"] == trial.params["agent_0.learning_rate"]
    assert per_agent["agent_1"]["learning_rate"] == trial.params["agent_1.learning_rate"]
    assert trial.params == {"agent_0.learning_rate": 1e-3, "agent_1.learning_rate": 1e-3}  # the default point
    sampled = study.trials[1].params
    assert sampled["agent_0.learning_rate"] != sampled["agent_1.learning_rate"]  # one draw per agent
    exp = load_experiment(tiny["export"])
    best = study.best_trial
    assert exp.tag == "tuned-per-agent" and exp.algo == ["ppo", "ppo"]
    assert exp.hyperparams["ppo"] == best.user_attrs["per_agent_hyperparams"]["agent_0"]
    # The export trains exactly the best trial's agents: each its own set.
    for agent, (hyperparams, extractor) in agent_settings(exp).items():
        assert hyperparams == best.user_attrs["per_agent_hyperparams"][agent]
        assert extractor == best.user_attrs["per_agent_extractor"][agent]
    assert "each agent's set is its per_agent entry" in tiny["export"].read_text()


def test_trial_of_a_dead_local_worker_is_failed_and_retried(tiny):
    # A journal file has no heartbeats: a running trial whose process is gone on this host is released.
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tiny["storage"])))
    assert tune.main(tune_args(tiny, "--trials", "1")) == 0
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    study = optuna.load_study(study_name="tiny-dqn", storage=storage)
    orphan = study.ask({"learning_rate": optuna.distributions.FloatDistribution(1e-4, 1e-2, log=True)})
    orphan.set_user_attr("worker", f"{socket.gethostname()}:{dead.pid}")
    orphan.set_user_attr("worker_trial", orphan.number)
    assert tune.main(tune_args(tiny, "--trials", "2")) == 0
    trials = load(tiny).trials
    assert trials[1].state == TrialState.FAIL
    (retry,) = [t for t in trials if t.system_attrs.get("failed_trial") == 1]
    assert retry.state == TrialState.COMPLETE
    assert retry.params["learning_rate"] == orphan.params["learning_rate"]
    assert len(finished(load(tiny))) == 2


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--algo", "dqm"], "error: unknown algorithm 'dqm' (did you mean 'dqn'?); accepted: dqn, ppo"),
        (["--storage", "foo://x"], "error: unsupported storage URL 'foo://x': give sqlite:///FILE.db"),
        (
            ["--storage", "postgresql://postgres@127.0.0.1:1/test"],
            "error: cannot connect to storage postgresql://postgres@127.0.0.1:1/test: connection to server",
        ),
        (["--storage", "mystudy.db"], "error: unsupported storage 'mystudy.db'"),
        (["--trials", "-1"], "error: --trials must be an integer >= 1, got -1"),
        (["--workers", "0"], "error: --workers must be an integer >= 1, got 0"),
        (["--timeout", "-5"], "error: --timeout must be a number of seconds > 0, got -5"),
        (["--evals", "9"], "error: --evals (9) exceeds the per-trial budget (4)"),
        (["--pruner", "medain"], "error: unknown pruner 'medain' (did you mean 'median'?)"),
        (
            ["--heartbeat", "5", "--grace-period", "5"],
            "error: --grace-period must be longer than --heartbeat",
        ),
        (["--config", "missing.yaml"], "error: cannot read config file 'missing.yaml'"),
        (["--study", "a/b"], "error: study name 'a/b' must be letters"),
        (["--episodes", "x"], "error: argument --episodes: invalid int value: 'x'"),
        (["--copy-to", "copy.db"], "error: --copy-to 'copy.db': give a journal file path ending in .log"),
    ],
)
def test_bad_input_is_one_error_line(tiny, capsys, argv, message):
    args = tune_args(tiny, "--trials", "1")
    args += argv
    if "--algo" in argv:
        args = args[2:]  # the argv's --algo replaces the default one
    assert tune.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(message), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not tiny["storage"].exists()  # rejected before any storage was opened


#: Every registered algorithm on every kind of action it takes (``tune --algo <name>`` on each).
REAL_SPACES = [(name, kind) for name, algo in ALGORITHMS.items() for kind in algo.action_spaces]


@pytest.mark.parametrize(("algo", "kind"), REAL_SPACES, ids=[f"{a}-{k}" for a, k in REAL_SPACES])
def test_a_study_runs_the_registrys_own_space_and_exports(paths, algo, kind, capsys):
    """``tune --algo <name>`` with the registry's own search space, on discrete or continuous actions: the default
    point first, a sampled trial, and an export that trains as is."""
    if kind == "continuous":
        continuous = {**TINY_EXPERIMENT["env"], "action": {"type": "ContinuousAction"}}
        paths["config"].write_text(yaml.safe_dump({**TINY_EXPERIMENT, "env": continuous, "algo": algo}))
    assert tune.main(tune_args(paths, "--trials", "2", algo=algo)) == 0
    study = load(paths, f"tiny-{algo}")
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    assert study.trials[0].params == ALGORITHMS[algo].default_point
    defaults = dict(DEFAULT_HYPERPARAMS[algo])
    if defaults.get("ent_coef") == 0.0:  # off the log scale: the default point holds its floor
        defaults["ent_coef"] = spaces.ENT_COEF_FLOOR
    assert study.trials[0].user_attrs["hyperparams"] == defaults and study.trials[0].user_attrs["defaults"] is True
    assert study.trials[1].params != study.trials[0].params
    assert "raise --episodes" in capsys.readouterr().err  # the 4-episode budget is short of the sampled updates
    exp = load_experiment(paths["export"])
    assert exp.algo == [algo, algo] and exp.hyperparams == {algo: study.best_trial.user_attrs["hyperparams"]}
    assert exp.env["action"]["type"] == ("ContinuousAction" if kind == "continuous" else "DiscreteMetaAction")


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_search_spaces_only_produce_valid_hyperparameters(algo):
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(200):
        trial = study.ask()
        hyperparams, extractor = ALGORITHMS[algo].space(trial)
        validate_hyperparams(algo, hyperparams)
        assert set(extractor) == {"n_filters", "features_dim"}
        if ALGORITHMS[algo].on_policy and "batch_size" in hyperparams:  # minibatches tile the rollout
            assert hyperparams["batch_size"] <= hyperparams["n_steps"]
            assert hyperparams["n_steps"] % hyperparams["batch_size"] == 0
        if "gradient_steps" in hyperparams:
            assert 1 <= hyperparams["gradient_steps"] <= hyperparams["train_freq"]
        assert 0.7 <= hyperparams["gamma"] <= 0.999
        study.tell(trial, 0.0)


class RecordingTrial(optuna.trial.FixedTrial):
    """A fixed trial that records which parameters the space asked for."""

    def __init__(self, params: dict[str, Any]) -> None:
        super().__init__(params)
        self.asked: list[str] = []

    def _suggest(self, name: str, distribution: Any) -> Any:
        self.asked.append(name)
        return super()._suggest(name, distribution)


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_default_point_gives_the_default_hyperparameters(algo):
    trial = RecordingTrial(ALGORITHMS[algo].default_point)
    hyperparams, extractor = ALGORITHMS[algo].space(trial)
    assert sorted(trial.asked) == sorted(ALGORITHMS[algo].default_point)  # every raw value used, none missing
    expected = dict(DEFAULT_HYPERPARAMS[algo])
    # An entropy coefficient of 0 (PPO, A2C, RecurrentPPO) is off its log scale: the point holds the scale's floor.
    if expected.get("ent_coef") == 0.0:
        assert hyperparams.pop("ent_coef") == spaces.ENT_COEF_FLOOR == ALGORITHMS[algo].default_point["ent_coef"]
        expected.pop("ent_coef")
    assert {k: hyperparams[k] for k in expected} == expected
    assert set(hyperparams) == set(expected)
    assert extractor == {key: EXTRACTOR_DEFAULTS[key] for key in ("n_filters", "features_dim")}


def test_evaluation_points_are_evenly_spaced_and_end_at_the_budget():
    assert evaluation_points(1000, 4) == [250, 500, 750, 1000]
    assert evaluation_points(5, 2) == [2, 5]
    assert evaluation_points(3, 3) == [1, 2, 3]


# ------------------------------------------------------------------------------------------------------------
# The export never replaces another study's export unless asked to
# ------------------------------------------------------------------------------------------------------------


def test_export_of_another_study_is_never_replaced(tiny, monkeypatch, capsys):
    export = tiny["out"] / "best.yaml"  # the default export: the study's own folder
    export.parent.mkdir(parents=True)
    export.write_text("# a hand-written experiment\nname: tiny\n")
    args = ["--algo", "dqn", "--config", str(tiny["config"]), "--storage", str(tiny["storage"])]
    args += ["--out", str(tiny["out"]), "--eval-episodes", "2", "--evals", "2", "--sampler-seed", "0"]

    assert tune.main([*args, "--trials", "1"]) == 2  # refused before any trial runs
    err = capsys.readouterr().err
    assert err.startswith(f"error: {export} records no study it came from, not a trial of this study ('tiny-dqn'")
    assert f"give --export {export} (or --force) to replace it" in err and err.count("\n") == 1
    assert export.read_text() == "# a hand-written experiment\nname: tiny\n"
    assert not load(tiny).get_trials(states=(TrialState.COMPLETE,))

    assert tune.main([*args, "--trials", "1", "--force"]) == 0
    origin = export_origin(export.read_text())
    assert origin is not None and origin["study"] == "tiny-dqn" and origin["trial"] == 0
    # The study it came from may update it: resuming, or --report.
    assert tune.main([*args, "--trials", "2"]) == 0
    assert tune.main([*args, "--trials", "2", "--report"]) == 0
    exported = export.read_text()
    assert export_origin(exported)["trial"] == load(tiny).best_trial.number  # type: ignore[index]

    # Another study (here: the same name in a fresh storage) must not replace it ...
    capsys.readouterr()
    other = [*args[:4], "--storage", str(tiny["storage"].with_name("other.log")), *args[6:]]
    assert tune.main([*other, "--trials", "1"]) == 2
    assert "holds trial" in capsys.readouterr().err
    assert export.read_text() == exported
    # ... unless --export names the file.
    assert tune.main([*other, "--trials", "1", "--export", str(export)]) == 0
    assert export.read_text() != exported


def test_the_quick_start_in_a_fresh_checkout_exports_into_the_studys_own_folder(tmp_path, monkeypatch, capsys):
    # The quick-start: the paper experiment, the default study name, storage and export. It used to be
    # refused because the default export was the committed experiments/tuned/paper_dqn.yaml of another study.
    (tmp_path / "experiments" / "tuned").mkdir(parents=True)
    for name in ("experiments/paper.yaml", "experiments/tuned/paper_dqn.yaml"):
        (tmp_path / name).write_bytes((PROJECT_ROOT / name).read_bytes())
    monkeypatch.chdir(tmp_path)
    argv = shlex.split("--algo dqn --config experiments/paper.yaml --trials 1 --episodes 1 --evals 1 --eval-episodes 1")
    assert tune.main(argv) == 0
    err = capsys.readouterr().err
    # One episode of the paper's highway-v0 is at most 40 decisions: no learning_starts of the space is reached.
    warning = (
        "warning: each trial has at most 40 env steps per model (1 episodes x 40 steps), not above every "
        "learning_starts the dqn search space samples (50-2000): no trial takes a gradient step"
    )
    assert warning in err
    assert err.index(warning) < err.index("trial 0")  # before the trials, not after
    export = Path("tuning/studies/paper-dqn/best.yaml")
    origin = export_origin(export.read_text())
    assert origin is not None and origin["study"] == "paper-dqn"
    committed = (PROJECT_ROOT / "experiments/tuned/paper_dqn.yaml").read_bytes()
    assert (tmp_path / "experiments/tuned/paper_dqn.yaml").read_bytes() == committed
    # A rerun with another budget says how to resume the study or how to start another one, in one line.
    assert tune.main([*argv[:-6], "--episodes", "2", *argv[-4:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: study 'paper-dqn' was created with episodes=1")
    assert err.endswith("resume it with --episodes 1, or start a new study with --study paper-dqn-ep2\n")


def _committed_study(tmp_path: Path, name: str) -> optuna.Study:
    journal = tmp_path / f"{name}.log"  # a copy: opening a journal may write its lock file next to it
    journal.write_bytes((PROJECT_ROOT / f"tuning/results/{name}/study.log").read_bytes())
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal)))
    return optuna.load_study(study_name=name, storage=storage)


def test_the_committed_exports_are_recognised_by_their_own_studies(tmp_path):
    # An export written before the origin line: the prose header names study, trial and value.
    origin = export_origin((PROJECT_ROOT / "experiments/tuned/paper_dqn_ep300.yaml").read_text())
    assert origin == {"study": "paper-dqn", "trial": 12, "value": "14.3562"}
    study = _committed_study(tmp_path, "paper-dqn")
    assert study_holds(study, origin)
    assert not study_holds(study, {**origin, "value": "14.3563"})
    assert not study_holds(study, {**origin, "trial": 11})
    assert not study_holds(study, {**origin, "started": "2020-01-01T00:00:00"})
    # The full-budget study on PostgreSQL, read from its committed journal copy.
    origin = export_origin((PROJECT_ROOT / "experiments/tuned/paper_dqn.yaml").read_text())
    assert {k: origin[k] for k in ("study", "trial")} == {"study": "paper-dqn-ep1000", "trial": 11}
    study = _committed_study(tmp_path, "paper-dqn-ep1000")
    assert study_holds(study, origin)
    assert not study_holds(study, {**origin, "trial": 12})
    assert not study_holds(study, {**origin, "started": "2020-01-01T00:00:00"})


# ------------------------------------------------------------------------------------------------------------
# Workers started together on a new storage (helpers.run_together, which the PostgreSQL tests use too)
# ------------------------------------------------------------------------------------------------------------


def test_workers_started_together_on_new_sqlite_databases_all_open_it(paths, tmp_path):
    # SQLite has no advisory lock: open_storage retries an attempt that lost the race to create a table.
    rounds = []
    for number in range(5):
        argv = tune_args(paths, "--storage", f"sqlite:///{tmp_path}/round{number}.db", "--study", "s")
        rounds.append(tune.settings_from_args(tune.build_parser().parse_args(argv), argv))
    for settings, outcomes in zip(rounds, run_together(list(rounds), processes=4), strict=True):
        assert outcomes == [(0, "")] * 4, outcomes
        storage = rdb_url(settings.storage)
        assert optuna.get_all_study_names(storage) == ["s"]
        (trial,) = optuna.load_study(study_name="s", storage=storage).trials  # the defaults, enqueued once
        assert trial.state == TrialState.WAITING and trial.user_attrs["defaults"] is True


def test_a_storage_that_is_not_a_database_is_not_called_a_bad_url(paths, capsys):
    not_a_database = paths["config"].with_name("study.db")
    not_a_database.write_text("not a database")
    url = f"sqlite:///{not_a_database}"
    assert tune.main(tune_args(paths, "--storage", url, "--trials", "1")) == 2
    err = capsys.readouterr().err
    assert err == f"error: storage {url}: creating or reading Optuna's tables failed: file is not a database\n"


# ------------------------------------------------------------------------------------------------------------
# A budget too short for the search space warns before the trials run
# ------------------------------------------------------------------------------------------------------------


def _warning(paths: dict[str, Path], *extra: str, algo: str = "dqn") -> str | None:
    args = tune.build_parser().parse_args(tune_args(paths, "--evals", "1", *extra, algo=algo))
    return budget_warning(tune.settings_from_args(args, []))


def test_a_budget_below_every_sampled_first_update_warns_that_no_trial_learns(paths):
    # The real spaces: DQN samples learning_starts 50 .. 2000; the tiny experiment's episodes have 5 decisions.
    warning = _warning(paths, "--episodes", "4")
    assert warning == (
        "warning: each trial has at most 20 env steps per model (4 episodes x 5 steps), not above every "
        "learning_starts the dqn search space samples (50-2000): no trial takes a gradient step, every trial "
        "scores as its untrained networks; raise --episodes to 401 or more for every trial to learn"
    )
    # PPO learns after its first full rollout (n_steps 64 .. 2048) in an episode budget ...
    warning = _warning(paths, "--episodes", "4", algo="ppo")
    assert warning is not None and "below every n_steps the ppo search space samples (64-2048)" in warning
    # ... while a --timesteps budget always finishes the rollout (SB3's learn), so every PPO trial learns.
    assert _warning(paths, "--timesteps", "10", algo="ppo") is None


def test_a_budget_below_some_sampled_learning_starts_names_the_trials_that_learn_nothing(paths):
    warning = _warning(paths, "--timesteps", "500")
    assert warning == (
        "warning: each trial has exactly 500 env steps per model, not above some learning_starts the dqn search "
        "space samples (50-2000): trials that sample learning_starts 500 or more take no gradient step and score "
        "as their untrained networks; raise --timesteps to 2001 or more for every trial to learn"
    )
    assert _warning(paths, "--timesteps", "2001") is None
    assert _warning(paths, "--episodes", "401") is None


def test_ctrl_c_before_the_trials_start_is_one_line_and_exit_130(tiny, monkeypatch, capsys):
    # E.g. while the journal file's lock is awaited: no traceback.
    def interrupted(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(tune, "open_storage", interrupted)
    assert tune.main(tune_args(tiny, "--trials", "1")) == 130
    assert capsys.readouterr().err == "interrupted\n"


def test_a_journal_lock_left_by_a_killed_worker_can_be_recognised_as_stale(tmp_path, monkeypatch):
    # Optuna's journal lock is a symlink to the journal file; a killed writer leaves it, and Optuna releases it after
    # its grace period only if the link resolves. With the default, relative storage path it used to dangle.
    from ind_sb3.tuning.storage import open_storage

    monkeypatch.chdir(tmp_path)
    settings = TuneSettings(algo="dqn", config="", experiment={}, study="s", storage="tuning/studies/s.log", trials=1)
    storage = open_storage(settings)
    optuna.create_study(storage=storage, study_name="s")
    lock = storage._backend._lock  # type: ignore[attr-defined]
    assert lock.acquire()  # the writer is killed here, holding the lock
    lock_file = Path("tuning/studies/s.log.lock")
    assert lock_file.is_symlink() and lock_file.exists()  # resolves: its staleness can be seen
