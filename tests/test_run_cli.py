"""``python -m ind_sb3.run``: run folder contents, loadable models, rerun from config.yaml, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from stable_baselines3 import DQN, PPO

from ind_sb3.experiment import load_experiment
from ind_sb3.learners.checkpoint import latest_checkpoint
from ind_sb3.run import main

from .helpers import start_run_until_episodes

# Small traffic, short episodes and a DQN that learns within them (the default experiment trains DQN). An
# override for an algorithm no agent uses is refused, so PPO's settings are added only where PPO trains.
TINY = ["--set", "env.vehicles_count=5", "--set", "env.duration=6", "--set", "dqn.learning_starts=10", "--no-progress"]
TINY_PPO = ["--set", "ppo.n_steps=16", "--set", "ppo.batch_size=8"]


def run_folder(out: Path) -> Path:
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    return folder


def test_paper_config_mixed_algorithms_writes_complete_run_folder(tmp_path, capsys):
    code = main(
        [
            "--config",
            "experiments/paper.yaml",
            "--algo",
            "dqn,ppo,dqn",
            "--episodes",
            "3",
            "--out",
            str(tmp_path),
            *TINY,
            *TINY_PPO,
        ]
    )
    assert code == 0
    folder = run_folder(tmp_path)
    assert folder.name.startswith("paper__dqn-ppo-dqn__s0__")
    for name in (
        "config.yaml",
        "command.txt",
        "versions.yaml",
        "episodes.csv",
        "summary.yaml",
        "learning_curve.png",
        "models/agent_0.zip",
        "models/agent_1.zip",
        "models/agent_2.zip",
    ):
        assert (folder / name).is_file(), name
    config = yaml.safe_load((folder / "config.yaml").read_text())
    assert config["env_id"] == "highway-v0" and config["env"]["vehicles_density"] == 5
    assert config["env"]["vehicles_count"] == 5 and config["env"]["collision_reward"] == -1  # full config
    assert config["algo"] == ["dqn", "ppo", "dqn"] and config["episodes"] == 3 and config["seed"] == 0
    assert [a["seed"] for a in config["agents"]] == [0, 1, 2]
    assert config["agents"][1]["kwargs"]["n_steps"] == 16
    assert "stable_baselines3" in yaml.safe_load((folder / "versions.yaml").read_text())
    assert "--algo dqn,ppo,dqn" in (folder / "command.txt").read_text()

    episodes = pd.read_csv(folder / "episodes.csv")
    assert {"episode", "agent", "algo", "score", "length", "crashed", "spawn_crash", "mean_speed"} <= set(episodes)
    assert len(episodes) == 9 and sorted(episodes["episode"].unique()) == [0, 1, 2]
    assert list(episodes.groupby("agent")["algo"].first()) == ["dqn", "ppo", "dqn"]
    for agent in ("agent_0", "agent_1", "agent_2"):
        assert (folder / "logs" / agent / "progress.csv").is_file()

    obs = np.zeros((5, 6), dtype=np.float32)
    for agent, cls in (("agent_0", DQN), ("agent_1", PPO), ("agent_2", DQN)):
        model = cls.load(folder / "models" / f"{agent}.zip", device="cpu")
        action, _ = model.predict(obs, deterministic=True)
        assert 0 <= int(action) < 5

    out = capsys.readouterr().out
    assert "agent_1   ppo" in out and str(folder / "learning_curve.png") in out
    # The end-of-run list names everything the run folder holds, the checkpoint a --resume would use included.
    listed = [line.strip() for line in out.split("\nwrote:\n", 1)[1].splitlines()]
    checkpoint = latest_checkpoint(folder)
    assert checkpoint is not None
    expected = [
        *(str(folder / name) for name in ("config.yaml", "command.txt", "versions.yaml", "episodes.csv")),
        str(folder / "summary.yaml"),
        *(str(folder / "models" / f"agent_{i}.zip") for i in range(3)),
        str(folder / "learning_curve.png"),
        f"{folder / 'logs'}/",
        f"{checkpoint}/",
        str(folder / "checkpoints" / "run.yaml"),
    ]
    assert listed == expected


def test_a_resumed_run_continues_the_progress_window_from_the_episodes_already_written(tmp_path, monkeypatch):
    import ind_sb3.run as run_module

    assert main(["--episodes", "5", "--checkpoint-every", "2", "--out", str(tmp_path), *TINY]) == 0
    folder = run_folder(tmp_path)
    (folder / "summary.yaml").unlink()  # as if killed after its last checkpoint (episode 4)
    checkpoint = latest_checkpoint(folder)
    assert checkpoint is not None and checkpoint.name == "episode_000004"
    windows: list[list[int]] = []

    class RecordingBar(run_module._ProgressBar):
        def __call__(self, records, progress):
            windows.append([episode[0].episode for episode in self.recent])  # the window the new episode joins
            super().__call__(records, progress)

    monkeypatch.setattr(run_module, "_ProgressBar", RecordingBar)
    assert main(["--resume", str(folder), "--no-progress"]) == 0
    assert windows == [[0, 1, 2, 3]]  # not [] (the window restarted at every resume)


def test_the_progress_window_keeps_the_last_20_episodes_of_a_resumed_run():
    from ind_sb3.results.metrics import EpisodeRecord
    from ind_sb3.run import PROGRESS_WINDOW, _ProgressBar

    assert PROGRESS_WINDOW == 20
    exp = load_experiment(base={"episodes": 30})
    bar = _ProgressBar(exp, enabled=False)
    fields = {"length": 5, "crashed": False, "spawn_crash": False, "truncated": True, "mean_speed": 20.0}
    fields |= {"distance": 100.0, "right_lane_share": 0.5}
    earlier = [
        EpisodeRecord(episode=e, agent=f"agent_{i}", algo="dqn", score=float(e), **fields)
        for e in range(25)
        for i in range(3)
    ]
    bar.resumed(earlier)
    assert [episode[0].episode for episode in bar.recent] == list(range(5, 25))
    assert all(len(episode) == 3 for episode in bar.recent) and bar.bar.n == 25
    bar.close()


def test_qrdqn_mixed_with_dqn_trains_and_evaluates(tmp_path):
    from sb3_contrib import QRDQN

    from ind_sb3.evaluate import main as evaluate_main

    qrdqn = ["--set", "qrdqn.learning_starts=10", "--set", "qrdqn.policy_kwargs.n_quantiles=9"]
    args = ["--algo", "qrdqn,dqn,dqn", "--episodes", "3", "--out", str(tmp_path), *TINY, *qrdqn]
    assert main(args) == 0
    folder = run_folder(tmp_path)
    assert folder.name.startswith("default__qrdqn-dqn-dqn__s0__")
    config = yaml.safe_load((folder / "config.yaml").read_text())
    # The override keeps qrdqn.yml's other keys; the record names the CNN under the quantile head.
    assert config["hyperparams"]["qrdqn"]["policy_kwargs"] == {"n_quantiles": 9}
    policy = config["agents"][0]["kwargs"]["policy_kwargs"]
    assert policy["n_quantiles"] == 9 and policy["features_extractor_class"] == "ind_sb3.features.KinematicsCNN"
    model = QRDQN.load(folder / "models" / "agent_0.zip", device="cpu")
    assert model.n_quantiles == 9 and model.num_timesteps > 10 and model._n_updates > 0
    assert list(pd.read_csv(folder / "episodes.csv").groupby("agent")["algo"].first()) == ["qrdqn", "dqn", "dqn"]
    assert evaluate_main([str(folder), "--episodes", "2"]) == 0
    evaluated = pd.read_csv(folder / "eval" / "seed0__ep2" / "eval.csv")
    assert len(evaluated) == 6 and set(evaluated["algo"]) == {"qrdqn", "dqn"}


#: Small rollouts for the on-policy learners, so that each one updates within three tiny episodes.
TINY_ON_POLICY = {
    "a2c": ["--set", "a2c.n_steps=4"],
    "trpo": ["--set", "trpo.n_steps=8", "--set", "trpo.batch_size=8"],
    "recurrentppo": ["--set", "recurrentppo.n_steps=8", "--set", "recurrentppo.batch_size=8"],
    "ppo": ["--set", "ppo.n_steps=8", "--set", "ppo.batch_size=8"],
}


@pytest.mark.parametrize("algos", ["a2c,dqn,trpo", "recurrentppo,ppo,dqn"])
def test_a2c_trpo_and_recurrentppo_mixed_with_others_train_and_evaluate(tmp_path, algos):
    from ind_sb3.learners.algorithms import ALGORITHMS

    names = algos.split(",")
    tiny = [arg for algo in dict.fromkeys(names) for arg in TINY_ON_POLICY.get(algo, [])]
    assert main(["--algo", algos, "--episodes", "3", "--out", str(tmp_path), *TINY, *tiny]) == 0
    folder = run_folder(tmp_path)
    assert folder.name.startswith(f"default__{algos.replace(',', '-')}__s0__")
    config = yaml.safe_load((folder / "config.yaml").read_text())
    for i, algo in enumerate(names):
        spec = config["agents"][i]
        assert spec["algo"] == algo and spec["policy"] == ALGORITHMS[algo].policy
        assert spec["kwargs"]["policy_kwargs"]["features_extractor_class"] == "ind_sb3.features.KinematicsCNN"
        model = ALGORITHMS[algo].sb3_class.load(folder / "models" / f"agent_{i}.zip", device="cpu")
        assert type(model) is ALGORITHMS[algo].sb3_class and model._n_updates > 0, algo
    assert list(pd.read_csv(folder / "episodes.csv").groupby("agent")["algo"].first()) == names
    from ind_sb3.evaluate import main as evaluate_main

    assert evaluate_main([str(folder), "--episodes", "2"]) == 0
    evaluated = pd.read_csv(folder / "eval" / "seed0__ep2" / "eval.csv")
    assert len(evaluated) == 6 and set(evaluated["algo"]) == set(names)


def test_rerun_from_config_yaml_reproduces_episodes(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["--episodes", "2", "--out", str(first), *TINY]) == 0
    config = run_folder(first) / "config.yaml"
    assert main(["--config", str(config), "--out", str(second), "--no-progress"]) == 0
    a = pd.read_csv(run_folder(first) / "episodes.csv")
    b = pd.read_csv(run_folder(second) / "episodes.csv")
    pd.testing.assert_frame_equal(a, b)


def test_run_folder_is_never_reused(tmp_path):
    args = ["--episodes", "1", "--out", str(tmp_path), *TINY]
    assert main(args) == 0 and main(args) == 0
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2


def test_timesteps_budget(tmp_path):
    tiny = [*TINY[:4], *TINY_PPO, "--no-progress"]
    assert main(["--algo", "ppo", "--agents", "1", "--timesteps", "20", "--out", str(tmp_path), *tiny]) == 0
    summary = yaml.safe_load((run_folder(tmp_path) / "summary.yaml").read_text())
    assert summary["agent_timesteps"] == {"agent_0": 32}  # two 16-step rollouts


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algo", "evolution"], "unknown algorithm 'evolution'; accepted: dqn, ppo, qrdqn, a2c, trpo, recurrentppo"),
        (["--algo", "dqm"], "unknown algorithm 'dqm' (did you mean 'dqn'?)"),
        (["--agents", "0"], "--agents must be an integer >= 1, got 0"),
        (["--episodes", "-3"], "episodes must be an integer >= 1, got -3"),
        (["--timesteps", "0"], "timesteps must be an integer >= 1, got 0"),
        (["--algo", "dqn,ppo"], "algo list has 2 entries (dqn,ppo) but there are 3 agents"),
        (["--set", "env.vehicle_density=2"], "unknown highway-v0 config key 'vehicle_density' (did you mean"),
        (
            ["--set", "dqn.learning_rat=0.1"],
            "unknown dqn hyperparameter 'learning_rat' (did you mean 'learning_rate'",
        ),
        (
            ["--set", "dqn.learning_rate=-1"],
            "invalid hyperparameter dqn.learning_rate=-1: must be in (0, inf]",
        ),
        (["--set", "ppo.n_steps=abc"], "invalid hyperparameter ppo.n_steps='abc': an integer"),
        (
            ["--set", "qrdqn.n_quantiles=0"],
            "unknown qrdqn hyperparameter 'n_quantiles' (a keyword of qrdqn's policy: set "
            "qrdqn.policy_kwargs.n_quantiles)",
        ),
        (
            ["--algo", "qrdqn", "--set", "qrdqn.policy_kwargs.n_quantiles=0"],
            "invalid hyperparameter qrdqn.policy_kwargs.n_quantiles=0: an integer >= 1",
        ),
        (["--algo", "a2c", "--set", "a2c.batch_size=8"], "unknown a2c hyperparameter 'batch_size'"),
        (["--algo", "a2c", "--set", "a2c.n_steps=0"], "invalid hyperparameter a2c.n_steps=0: must be in [1, inf]"),
        (
            ["--algo", "trpo", "--set", "trpo.target_kl=0"],
            "invalid hyperparameter trpo.target_kl=0: must be in (0, inf]",
        ),
        (
            ["--algo", "trpo", "--set", "trpo.n_steps=1"],
            "trpo.n_steps=1: TRPO normalises the advantages over each rollout of n_steps x 1 env = 1 step, which "
            "needs at least 2; give trpo.n_steps >= 2 (or trpo.normalize_advantage=false)",
        ),
        (
            ["--algo", "recurrentppo", "--set", "recurrentppo.batch_size=1"],
            "recurrentppo.batch_size=1: RecurrentPPO normalises the advantages over each minibatch",
        ),
        (
            ["--algo", "recurrentppo", "--set", "recurrentppo.lstm_hidden_size=8"],
            "unknown recurrentppo hyperparameter 'lstm_hidden_size' (a keyword of recurrentppo's policy: set "
            "recurrentppo.policy_kwargs.lstm_hidden_size)",
        ),
        (
            ["--algo", "recurrentppo", "--set", "recurrentppo.policy_kwargs.lstm_hidden_size=0"],
            "invalid hyperparameter recurrentppo.policy_kwargs.lstm_hidden_size=0: an integer >= 1",
        ),
        (["--set", "dqn.gamma=1.5"], "invalid hyperparameter dqn.gamma=1.5: must be in (0, 1]"),
        (["--set", "extractor.n_filters=0"], "extractor.n_filters must be an integer >= 1"),
        (["--set", "nonsense"], "--set expects key=value"),
        (["--set", "foo.bar=1"], "unknown --set key 'foo.bar'"),
        # An override no agent reads would be dropped silently: refused, naming the run's algorithms.
        (
            ["--algo", "dqn", "--set", "ppo.learning_rate=0.1"],
            "--set ppo.learning_rate=0.1 sets a ppo hyperparameter, but no agent uses ppo; this run's "
            "algorithms: dqn (--set <algo>.<key>=... for one of them, or --algo ppo)",
        ),
        (
            ["--algo", "dqn,ppo,dqn", "--set", "hyperparams.qrdqn.learning_starts=5"],
            "--set hyperparams.qrdqn.learning_starts=5 sets a qrdqn hyperparameter, but no agent uses qrdqn; "
            "this run's algorithms: dqn, ppo",
        ),
        (["--config", "missing.yaml"], "cannot read config file 'missing.yaml'"),
        (["--set", "env_id=parking-v0"], "unknown env id 'parking-v0'"),
        # The default experiment's highway keys do not exist on the merge.
        (["--set", "env_id=merge-v0"], "unknown merge-v0 config key 'vehicles_density'"),
        (["--episodes", "2", "--timesteps", "3"], "not allowed with argument"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(args, message, tmp_path, capsys):
    code = main([*args, "--out", str(tmp_path / "runs")] if "--out" not in args else args)
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_bad_yaml_and_unwritable_out(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: {vehicles_density: 2\nalgo: dqn\n")
    assert main(["--config", str(bad)]) == 2
    assert "bad YAML in" in capsys.readouterr().err
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    assert main(["--config", str(listing)]) == 2
    assert "must hold a YAML mapping" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["--out", str(blocker / "runs"), "--episodes", "1"]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_cli_errors_have_no_traceback(tmp_path):
    for args in (["--algo", "sac"], ["--set", "dqn.batch_size=0"], ["--config", str(tmp_path)]):
        proc = subprocess.run(
            [sys.executable, "-m", "ind_sb3.run", *args, "--out", str(tmp_path / "r")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr and proc.stderr.startswith("error: ")
        assert proc.stderr.count("\n") == 1


def test_shared_run_writes_one_model_that_evaluates(tmp_path):
    from ind_sb3.evaluate import main as evaluate_main

    assert main(["--shared", "--algo", "dqn", "--episodes", "2", "--out", str(tmp_path), *TINY]) == 0
    folder = run_folder(tmp_path)
    assert folder.name.startswith("default__ps-dqn__s0__")
    assert sorted(p.name for p in (folder / "models").iterdir()) == ["shared.zip"]
    assert "--shared" in (folder / "command.txt").read_text()
    assert evaluate_main([str(folder), "--episodes", "2"]) == 0
    assert len(pd.read_csv(folder / "eval" / "seed0__ep2" / "eval.csv")) == 6


def test_shared_needs_one_algorithm(tmp_path, capsys):
    assert main(["--shared", "--algo", "dqn,ppo,dqn", "--out", str(tmp_path)]) == 2
    assert "--shared trains one model for all agents" in capsys.readouterr().err


def test_edited_derived_agents_block_is_rejected(tmp_path, capsys):
    assert main(["--episodes", "1", "--out", str(tmp_path / "a"), *TINY]) == 0
    config = run_folder(tmp_path / "a") / "config.yaml"
    data = yaml.safe_load(config.read_text())
    data["agents"][0]["kwargs"]["gamma"] = 0.5
    config.write_text(yaml.safe_dump(data))
    assert main(["--config", str(config), "--out", str(tmp_path / "b")]) == 2
    assert "'agents' is derived" in capsys.readouterr().err


def test_ctrl_c_keeps_the_models_and_episodes_trained_so_far(tmp_path):
    """SIGINT mid-training (it lands inside whichever model's learn() is running): exit 130, nothing lost."""
    import signal

    out = tmp_path / "runs"
    proc, episodes = start_run_until_episodes(out, TINY)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    folder = episodes.parent
    summary = yaml.safe_load((folder / "summary.yaml").read_text())
    assert summary["interrupted"] is True
    rows = pd.read_csv(episodes)
    assert len(rows) == 3 * summary["episodes"]  # whole episodes, every agent
    assert rows[["episode", "agent", "score", "length", "crashed"]].notna().all().all()
    for i in range(3):
        model = DQN.load(folder / "models" / f"agent_{i}.zip", device="cpu")
        assert model.num_timesteps > 0
