"""``crash_penalty``: the reward a model learns from loses the penalty on its agent's crash step; everything the
harness records (episode scores, boards) keeps the env's own reward; an unset penalty changes no config hash."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ind_sb3.config import ConfigError
from ind_sb3.experiment import experiment_record, load_experiment
from ind_sb3.learners.shared import train_shared
from ind_sb3.learners.training import train
from ind_sb3.results.run_folder import config_hash

pytestmark = pytest.mark.usefixtures("one_torch_thread")

PENALTY = 7.5


def experiment(**overrides: Any) -> Any:
    # Dense enough that random driving crashes in a few episodes; learning never starts, so that both runs of a
    # pair drive exactly the same (exploration's random actions only) and differ in the stored rewards alone.
    data: dict[str, Any] = {
        "name": "penalty-test",
        "env": {"vehicles_count": 8, "duration": 8, "vehicles_density": 2},
        "episodes": 6,
        "seed": 5,
        "hyperparams": {"dqn": {"learning_starts": 10_000}},
    }
    data.update(overrides)
    return load_experiment(base=data)


def stored(model: Any) -> tuple[np.ndarray, np.ndarray]:
    """Rewards and crash ends (terminations: on highway a crash) of a DQN replay buffer.

    A parameter-sharing buffer also holds black death's transitions of agents already done (zero observations,
    reward 0, done at the shared episode's end): only transitions from a real observation are an agent's.
    """
    buffer = model.replay_buffer
    rewards = buffer.rewards[: buffer.pos].copy()
    driving = np.any(buffer.observations[: buffer.pos].reshape(*rewards.shape, -1), axis=-1)
    ends = buffer.dones[: buffer.pos].astype(bool) & ~buffer.timeouts[: buffer.pos].astype(bool)
    return rewards, ends & driving


@pytest.mark.parametrize("shared", [False, True], ids=["independent", "parameter-sharing"])
def test_models_learn_from_the_penalised_reward_and_records_keep_the_envs(shared: bool) -> None:
    def run(penalty: float) -> Any:
        exp = experiment(crash_penalty=penalty)
        return train_shared(exp, "dqn") if shared else train(exp)

    plain, penalised = run(0.0), run(PENALTY)
    assert penalised.records == plain.records  # same driving, same scores: the env's reward
    crashes_seen = 0
    for agent in sorted(set(plain.models)):
        rewards, crashes = stored(plain.models[agent])
        shaped, shaped_crashes = stored(penalised.models[agent])
        assert np.array_equal(crashes, shaped_crashes)
        np.testing.assert_allclose(shaped, rewards - PENALTY * crashes, rtol=0, atol=1e-5)
        crashes_seen += int(crashes.sum())
    assert crashes_seen > 0  # the penalty was exercised
    assert sum(r.crashed for r in plain.records) > 0


def test_penalty_is_validated_and_only_a_set_penalty_changes_the_config_hash() -> None:
    base = experiment()
    assert base.crash_penalty == 0.0
    unset = dict(experiment_record(base))
    del unset["crash_penalty"]  # a run folder written before the key existed
    assert config_hash(experiment_record(base)) == config_hash(unset)
    assert config_hash(experiment_record(experiment(crash_penalty=2))) != config_hash(unset)
    for bad in (-1, "high", float("nan"), True):
        with pytest.raises(ConfigError, match=r"crash_penalty must be a number >= 0, got"):
            experiment(crash_penalty=bad)


def test_the_committed_crash_penalty_experiment_is_the_tuned_one_plus_its_penalty() -> None:
    root = Path(__file__).resolve().parents[1] / "experiments"
    shaped = load_experiment(root / "light_traffic_crash_penalty.yaml")
    tuned = load_experiment(root / "tuned" / "light_traffic_dqn.yaml")
    assert (shaped.crash_penalty, shaped.tag) == (20.0, "tuned-cp20")
    assert dataclasses.replace(shaped, crash_penalty=0.0, tag=tuned.tag) == tuned
