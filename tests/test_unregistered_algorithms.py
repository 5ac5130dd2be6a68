"""Library algorithms the registry leaves out (``UNFIT``): refused in one line by every command, and the reasons
the lines give still hold for the installed library (a release that changes them makes the test fail, so the
refusal is looked at again)."""

from __future__ import annotations

import gymnasium
import pytest
from sb3_contrib import ARS
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

from ind_sb3 import tune
from ind_sb3.benchmark import main as benchmark_main
from ind_sb3.experiment import load_experiment
from ind_sb3.features import KinematicsCNN
from ind_sb3.learners.algorithms import ALGORITHMS, UNFIT
from ind_sb3.run import main as run_main

from .helpers import PROJECT_ROOT, stock_single_agent_config

PAPER = str(PROJECT_ROOT / "experiments" / "paper.yaml")


@pytest.mark.parametrize(
    ("main", "argv", "refused", "instead"),
    [
        (run_main, ["--algo", "ars", "--episodes", "1"], "ars", "use ppo or trpo"),
        (run_main, ["--algo", "dqn,ars,dqn", "--episodes", "1"], "ars", "use ppo or trpo"),
        (run_main, ["--set", "ars.n_delta=4", "--episodes", "1"], "ars", "use ppo or trpo"),
        (tune.main, ["--algo", "ars", "--trials", "1"], "ars", "use ppo or trpo"),
        (benchmark_main, ["--config", PAPER, "--algos", "iars", "--seeds", "0"], "iars", "use ppo or trpo"),
        (benchmark_main, ["--config", PAPER, "--algos", "ps-ars", "--seeds", "0"], "ps-ars", "use ps-ppo or ps-trpo"),
        (benchmark_main, ["--config", PAPER, "--algos", "ppo,ars,ppo", "--seeds", "0"], "ars", "use ppo or trpo"),
    ],
)
def test_ars_is_refused_in_one_line_that_says_why_and_what_to_use(main, argv, refused, instead, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {refused} is not registered: sb3-contrib's ARS")
    assert f"; {instead}" in err
    assert not list(tmp_path.iterdir())  # refused before anything is written


def test_unfit_names_are_no_registered_algorithm():
    assert "ars" not in ALGORITHMS and set(UNFIT) == {"ars", "ps-ars"}


def test_ars_policy_takes_no_features_extractor():
    env = gymnasium.make("highway-v0")
    with pytest.raises(TypeError, match="features_extractor_class"):
        ARS("LinearPolicy", env, policy_kwargs={"features_extractor_class": KinematicsCNN}, device="cpu")


class _CountResets(VecEnvWrapper):
    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.resets = self.episodes = 0

    def reset(self):
        self.resets += 1
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.episodes += int(dones.sum())
        return obs, rewards, dones, infos


def test_ars_learn_resets_its_env_before_scoring_every_perturbed_policy():
    """One update of 2 x 2 candidates on stock highway-v0: a reset in ``_setup_learn``, then one before each
    candidate's episode (the episode the env's own reset after a crash began is never driven)."""
    exp = load_experiment(base={"env": {"controlled_vehicles": 1, "duration": 5}, "episodes": 1})
    env = _CountResets(DummyVecEnv([lambda: gymnasium.make("highway-v0", config=stock_single_agent_config(exp.env))]))
    model = ARS("LinearPolicy", env, n_delta=2, seed=0, device="cpu")
    model.learn(total_timesteps=1)
    assert model._n_updates == 1
    assert env.episodes == 2 * model.n_delta == 4
    assert env.resets == 1 + env.episodes
