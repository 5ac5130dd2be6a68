"""Every entry point: readable ``--help``, one-line errors for bad config files and unbuildable settings, no
files written for rejected input, "did you mean" for choices."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from ind_sb3 import benchmark, crossplay, evaluate, export, leaderboard, replay, reproduce, run, tune, zoo
from ind_sb3.cli import ArgumentParser, plain_text
from ind_sb3.config import DEFAULT_EXPERIMENT, ConfigError
from ind_sb3.evaluation.runs import evaluation_dir
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.training import check_buildable

MAINS: dict[str, Callable[[list[str]], int]] = {
    "run": run.main,
    "evaluate": evaluate.main,
    "benchmark": benchmark.main,
    "crossplay": crossplay.main,
    "export": export.main,
    "leaderboard": leaderboard.main,
    "replay": replay.main,
    "reproduce": reproduce.main,
    "tune": tune.main,
    "zoo": zoo.main,
}


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


# --------------------------------------------------------------------------------------------------------------
# --help
# --------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("command", sorted(MAINS))
def test_help_is_plain_text_and_exits_0(command, capsys):
    assert MAINS[command](["--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: python -m ind_sb3.")
    for markup in ("``", ":data:", ":func:", ":class:", ":mod:", "::\n"):
        assert markup not in text, (command, markup)


_INTERNAL_NAME = re.compile(r"\bind_sb3\.(?:results|evaluation|learners|envs|tuning|distributed|cells)\.\w+")


@pytest.mark.parametrize("command", sorted(MAINS))
def test_help_has_examples_and_argument_help_in_the_users_terms(command, capsys):
    assert MAINS[command](["--help"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^Examples?:$", text, re.MULTILINE), command
    examples = re.findall(rf"^ {{4}}python -m ind_sb3\.{command} ", text, re.MULTILINE)
    assert examples, f"{command} --help shows no example command line"
    # The arguments speak of files and values a user has, not of the package's functions.
    start = text.find("\npositional arguments:\n")
    arguments = text[start if start >= 0 else text.index("\noptions:\n") :]
    arguments = arguments.split("\nExample", 1)[0]
    assert not _INTERNAL_NAME.search(arguments), (command, _INTERNAL_NAME.search(arguments))


def test_help_shows_the_defaults(capsys):
    assert evaluate.main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--episodes N evaluation episodes (default: 100)" in text
    assert benchmark.main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "parent of the cells' run folders (default: runs/benchmark)" in text


def test_formatter_adds_only_meaningful_defaults():
    parser = ArgumentParser(prog="prog")
    parser.add_argument("--count", type=int, default=3, help="how many")
    parser.add_argument("--names", nargs="+", default=["a", "b"], help="names")
    parser.add_argument("--flag", action="store_true", help="a flag")
    parser.add_argument("--maybe", help="optional")
    parser.add_argument("--told", default=7, help="already says it (default 7)")
    text = " ".join(parser.format_help().split())
    assert "how many (default: 3)" in text and "names (default: a b)" in text
    assert "(default: False)" not in text and "(default: None)" not in text
    assert "already says it (default 7)" in text and "(default: 7)" not in text


def test_plain_text_strips_rest_markup():
    doc = (
        "Uses :data:`EVAL_SEED_BASE`, :func:`~ind_sb3.evaluation.loop.evaluation_seeds` and ``--seed``.\n\nExamples::\n"
    )
    assert plain_text(doc) == "Uses EVAL_SEED_BASE, evaluation_seeds and --seed.\n\nExamples:\n"


def test_invalid_choice_gets_did_you_mean(capsys):
    assert leaderboard.main(["board.csv", "--metric", "scor"]) == 2
    err = one_error_line(capsys)
    assert "invalid choice: 'scor' (did you mean 'score' or 'score_std'?); choose from 'score', " in err


# --------------------------------------------------------------------------------------------------------------
# Config files that are not experiment YAMLs
# --------------------------------------------------------------------------------------------------------------


def _config_file(tmp_path: Path, kind: str) -> tuple[Path, str]:
    path = tmp_path / f"{kind}.yaml"
    if kind == "binary":
        path.write_bytes(bytes(range(256)) * 4)
        return path, "is not a YAML text file (byte 0x80 at offset 128 is not UTF-8)"
    if kind == "nul":
        path.write_bytes(b"name: x\x00\n")
        return path, "bad YAML in"
    if kind == "list":
        path.write_text("- 1\n- 2\n")
        return path, "must hold a YAML mapping"
    if kind == "directory":
        path.mkdir()
        return path, "cannot read config file"
    return path, "cannot read config file"  # missing


def _argv(command: str, config: Path, tmp_path: Path) -> list[str]:
    out = str(tmp_path / "out")
    return {
        "run": ["--config", str(config), "--out", out, "--no-progress"],
        "evaluate": ["--baseline", "idle", "--config", str(config), "--out", out],
        "replay": ["--baseline", "idle", "--config", str(config), "--out", out],
        "benchmark": ["--config", str(config), "--algos", "idle", "--out", out, "--leaderboards", out],
        "tune": ["--algo", "dqn", "--config", str(config), "--storage", f"{out}/s.log", "--out", out],
    }[command]


@pytest.mark.parametrize("kind", ["binary", "nul", "list", "directory", "missing"])
@pytest.mark.parametrize("command", ["run", "evaluate", "replay", "benchmark", "tune"])
def test_bad_config_file_is_one_line_for_every_command(command, kind, tmp_path, capsys):
    config, message = _config_file(tmp_path, kind)
    assert MAINS[command](_argv(command, config, tmp_path)) == 2
    assert message in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_binary_config_has_no_traceback_from_the_command_line(tmp_path):
    config, message = _config_file(tmp_path, "binary")
    proc = subprocess.run(
        [sys.executable, "-m", "ind_sb3.run", "--config", str(config), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr


# --------------------------------------------------------------------------------------------------------------
# Settings the env or SB3 reject: named, and rejected before any file is written
# --------------------------------------------------------------------------------------------------------------

UNBUILDABLE = [
    (
        ["--set", "extractor.kernel_size=9"],
        "extractor.kernel_size=9 is larger than the observation, 5 x 6 (vehicles x features): give "
        "extractor.kernel_size <= 5",
    ),
    (
        ["--set", "env.observation.vehicles_count=1"],
        "env.observation.vehicles_count=1 makes the observation 1 x 6 (vehicles x features), smaller than the "
        "CNN's 2 x 2 kernel",
    ),
    (["--algo", "ppo", "--set", "ppo.n_steps=1"], "ppo.n_steps=1: PPO normalises the advantages over each rollout"),
    (["--algo", "ppo", "--set", "ppo.batch_size=1"], "ppo.batch_size=1: PPO normalises the advantages"),
    (["--set", "env.observation.features=[x]"], "env.observation.features (1 features) makes the observation 5 x 1"),
    (["--set", "env.initial_lane_id=9"], "env: highway-env cannot run highway-v0 with this env config (IndexError"),
    (
        ["--shared", "--set", "dqn.train_freq=[1, episode]"],
        "dqn.train_freq=[1, 'episode']: a shared model steps 3 agents as 3 envs",
    ),
    (["--set", "dqn.policy_kwargs={net_arch: [a]}"], "invalid dqn hyperparameters: "),
]


@pytest.mark.parametrize(("args", "message"), UNBUILDABLE)
def test_run_rejects_unbuildable_settings_before_the_run_folder(args, message, tmp_path, capsys):
    out = tmp_path / "runs"
    assert run.main([*args, "--episodes", "1", "--out", str(out), "--no-progress"]) == 2
    err = one_error_line(capsys)
    assert message in err
    if not args[-1].startswith("dqn."):
        assert "invalid dqn hyperparameters" not in err  # the culprit, not a guess
    assert not out.exists()


def _yaml(tmp_path: Path, **data: object) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump({"name": "probe", "episodes": 2, **data}))
    return path


BAD_YAMLS = [
    ({"extractor": {"kernel_size": 9}}, "extractor.kernel_size=9 is larger than the observation"),
    ({"env": {"observation": {"vehicles_count": 1}}}, "env.observation.vehicles_count=1 makes the observation"),
    ({"hyperparams": {"ppo": {"n_steps": 1}}}, "ppo.n_steps=1: PPO normalises"),
]


@pytest.mark.parametrize(("data", "message"), BAD_YAMLS)
def test_benchmark_rejects_unbuildable_settings_before_any_cell(data, message, tmp_path, capsys):
    config = _yaml(tmp_path, **data)
    argv = ["--config", str(config), "--algos", "idle", "ippo", "--seeds", "0", "1"]
    argv += ["--out", str(tmp_path / "runs"), "--leaderboards", str(tmp_path / "lb"), "--no-progress"]
    assert benchmark.main(argv) == 2
    assert f"{config}, method ippo: {message}" in one_error_line(capsys)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "lb").exists()


def test_tune_rejects_an_env_its_trials_cannot_build(tmp_path, capsys):
    config = _yaml(tmp_path, env={"observation": {"vehicles_count": 1}}, episodes=4)
    storage = tmp_path / "study.log"
    argv = ["--algo", "ppo", "--config", str(config), "--storage", str(storage), "--out", str(tmp_path / "out")]
    assert tune.main([*argv, "--trials", "1", "--evals", "1", "--export", str(tmp_path / "e.yaml")]) == 2
    assert "env.observation.vehicles_count=1 makes the observation" in one_error_line(capsys)
    assert not storage.exists() and not (tmp_path / "out").exists()


def test_check_buildable_counts_the_shared_models_envs():
    exp = load_experiment(base={**DEFAULT_EXPERIMENT, "algo": "ppo"}, overrides=["ppo.n_steps=1"])
    with pytest.raises(ConfigError, match=r"n_steps x 1 env = 1 step"):
        check_buildable(exp)
    check_buildable(exp, shared=True)  # one rollout step per agent: 3 samples, which PPO accepts


def test_build_model_names_the_extractor_when_it_does_not_fit():
    """Callers that skip check_buildable (library use, tuning trials) still get the culprit, not "dqn"."""
    from gymnasium import spaces

    from ind_sb3.learners.agents import build_model
    from ind_sb3.learners.coordinator import AgentVecEnv

    vec_env = AgentVecEnv(spaces.Box(-1, 1, (1, 6), dtype=np.float32), spaces.Discrete(5))
    with pytest.raises(ConfigError, match=r"^extractor.kernel_size=2 does not fit the 1 x 6 observation"):
        build_model("dqn", vec_env, seed=None)


def test_check_buildable_leaves_the_global_rngs_alone():
    exp = load_experiment(base={**DEFAULT_EXPERIMENT, "algo": "dqn,ppo,dqn"})
    torch_state, numpy_state = torch.random.get_rng_state(), np.random.get_state()
    check_buildable(exp)
    assert torch.equal(torch.random.get_rng_state(), torch_state)
    after = np.random.get_state()
    assert after[0] == numpy_state[0] and np.array_equal(after[1], numpy_state[1]) and after[2:] == numpy_state[2:]


# --------------------------------------------------------------------------------------------------------------
# evaluate --baseline
# --------------------------------------------------------------------------------------------------------------


def test_baseline_name_gets_did_you_mean(tmp_path, capsys):
    assert evaluate.main(["--baseline", "idmm", "--out", str(tmp_path / "out")]) == 2
    assert "unknown baseline 'idmm' (did you mean 'idm'?); accepted: random, idle, slower, idm" in one_error_line(
        capsys
    )
    assert not (tmp_path / "out").exists()


def test_baseline_without_config_uses_the_default_experiment_of_run(tmp_path, monkeypatch, capsys):
    seen = []
    real = evaluate.evaluate_baseline

    def spy(name, exp, *args, **kwargs):
        seen.append(exp)
        return real(name, exp, *args, **kwargs)

    monkeypatch.setattr(evaluate, "evaluate_baseline", spy)
    monkeypatch.chdir(tmp_path)
    assert evaluate.main(["--baseline", "slower", "--episodes", "1"]) == 0
    default = run.experiment_from_args(run.build_parser().parse_args([]))
    assert seen[0].env == default.env and seen[0].env_id == default.env_id
    out = evaluation_dir(tmp_path / "runs" / f"{default.name}__slower__eval", default.seed, 1)
    assert (out / "eval.csv").is_file()
