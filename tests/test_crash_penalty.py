"""The training-only penalties: ``crash_penalty`` on an agent's crash step, ``ttc_penalty`` on its close calls
(time to collision below ``ttc_threshold``). The reward a model learns from loses them; everything the harness
records (episode scores, boards) keeps the env's own reward; an unset penalty changes no config hash."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env, time_to_collision
from ind_sb3.envs.shaping import TrainingReward
from ind_sb3.experiment import experiment_record, load_experiment
from ind_sb3.learners.training import train
from ind_sb3.results.hashes import config_hash

from .helpers import place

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
        return train(exp, shared=shared)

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


@pytest.mark.parametrize("shared", [False, True], ids=["independent", "parameter-sharing"])
def test_models_learn_from_the_close_call_penalty_and_records_keep_the_envs(shared: bool) -> None:
    def run(**penalty: float) -> Any:
        exp = experiment(**penalty)
        return train(exp, shared=shared)

    plain, penalised = run(), run(ttc_penalty=0.5, ttc_threshold=3.0)
    assert penalised.records == plain.records  # same driving, same scores: the env's reward
    charged = 0
    for agent in sorted(set(plain.models)):
        rewards, crashes = stored(plain.models[agent])
        shaped, _ = stored(penalised.models[agent])
        cost = rewards - shaped
        assert np.all(cost >= -1e-6) and np.all(cost <= 0.5 + 1e-6)  # at most the penalty, never a bonus
        assert np.all(np.abs(cost[crashes]) < 1e-6)  # a crash step pays crash_penalty (0 here), not this one
        charged += int((cost > 1e-6).sum())
    assert charged > 0  # close calls happened and were charged


def test_the_close_call_penalty_follows_the_time_to_collision() -> None:
    env = make_env("highway-v0", {"controlled_vehicles": 3, "vehicles_count": 0, "lanes_count": 2})
    env.reset(seed=0)
    rear, middle, front = env.core.controlled_vehicles
    place(rear, 0, 100.0, 26.0)
    place(middle, 0, 130.0, 24.0)
    place(front, 1, 150.0, 20.0)  # the other lane: not ahead of the middle one
    length = middle.LENGTH
    # Only the rear one closes in on the middle one (2 m/s over a gap of 30 m minus a car length).
    assert time_to_collision(env.core, middle) == pytest.approx((30.0 - length) / 2.0)
    assert time_to_collision(env.core, rear) == pytest.approx((30.0 - length) / 2.0)
    assert time_to_collision(env.core, front) == float("inf")
    place(front, 0, 130.0 + length + 3.0, 20.0)  # now 3 m ahead of the middle one, 4 m/s slower
    assert time_to_collision(env.core, middle) == pytest.approx(0.75)
    shaping = TrainingReward(ttc_penalty=0.4, ttc_threshold=2.0)
    info = {"crashed": False}
    assert shaping(env, "agent_1", 0.9, info) == pytest.approx(0.9 - 0.4 * (1 - 0.75 / 2.0))
    assert shaping(env, "agent_2", 0.9, info) == pytest.approx(0.9 - 0.4 * (1 - 0.75 / 2.0))  # same pair
    assert shaping(env, "agent_0", 0.9, info) == 0.9  # 12.5 s: above the threshold
    assert shaping(env, "agent_1", 0.9, {"crashed": True}) == 0.9  # a crash step: crash_penalty's (0)
    assert TrainingReward(crash_penalty=5.0)(env, "agent_1", 0.9, {"crashed": True}) == pytest.approx(-4.1)
    assert TrainingReward()(env, "agent_1", 0.9, info) == 0.9
    env.close()


def test_penalty_is_validated_and_only_a_set_penalty_changes_the_config_hash() -> None:
    base = experiment()
    assert (base.crash_penalty, base.ttc_penalty, base.ttc_threshold) == (0.0, 0.0, 2.0)
    unset = dict(experiment_record(base))
    for key in ("crash_penalty", "ttc_penalty", "ttc_threshold"):
        del unset[key]  # a run folder written before the keys existed
    assert config_hash(experiment_record(base)) == config_hash(unset)
    assert config_hash(experiment_record(experiment(crash_penalty=2))) != config_hash(unset)
    assert config_hash(experiment_record(experiment(ttc_penalty=0.5))) != config_hash(unset)
    for key in ("crash_penalty", "ttc_penalty", "ttc_threshold"):
        for bad in (-1, "high", float("nan"), True):
            with pytest.raises(ConfigError, match=rf"{key} must be a number >= 0, got"):
                experiment(**{key: bad})
    with pytest.raises(ConfigError, match=r"ttc_threshold must be a number of seconds > 0, got 0"):
        experiment(ttc_threshold=0)


def test_the_committed_crash_penalty_experiment_is_the_tuned_one_plus_its_penalty() -> None:
    root = Path(__file__).resolve().parents[1] / "experiments"
    shaped = load_experiment(root / "light_traffic_crash_penalty.yaml")
    tuned = load_experiment(root / "tuned" / "light_traffic_dqn.yaml")
    assert (shaped.crash_penalty, shaped.tag) == (20.0, "tuned-cp20")
    assert dataclasses.replace(shaped, crash_penalty=0.0, tag=tuned.tag) == tuned


def test_the_committed_close_call_experiment_is_the_fine_observation_one_plus_its_penalty() -> None:
    root = Path(__file__).resolve().parents[1] / "experiments"
    shaped = load_experiment(root / "light_traffic_ttc.yaml")
    fine = load_experiment(root / "light_traffic_fine_obs.yaml")
    assert (shaped.ttc_penalty, shaped.ttc_threshold, shaped.tag) == (1.0, 4.0, "tuned-fine-obs-ttc")
    assert dataclasses.replace(shaped, ttc_penalty=0.0, ttc_threshold=2.0, tag=fine.tag) == fine


def test_the_committed_paper_close_call_experiment_is_the_tuned_one_plus_its_penalty() -> None:
    root = Path(__file__).resolve().parents[1] / "experiments"
    shaped = load_experiment(root / "paper_ttc.yaml")
    tuned = load_experiment(root / "tuned" / "paper_dqn.yaml")
    assert (shaped.ttc_penalty, shaped.ttc_threshold, shaped.tag) == (1.0, 4.0, "tuned-ttc")
    assert dataclasses.replace(shaped, ttc_penalty=0.0, ttc_threshold=2.0, tag=tuned.tag) == tuned


def test_the_shaping_layer_adds_the_training_reward_and_keeps_the_envs_signals() -> None:
    from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, build_env
    from ind_sb3.envs.scenarios import validate_env_config
    from ind_sb3.envs.shaping import TRAINING_REWARD, TrainingRewardWrapper, build_training_env

    config = validate_env_config("highway-v0", {"vehicles_count": 15, "vehicles_density": 2, "duration": 10})
    shaping = TrainingReward(crash_penalty=2.0, ttc_penalty=0.5, ttc_threshold=3.0)
    shaped, plain = build_training_env("highway-v0", config, shaping), build_env("highway-v0", config)
    assert (
        isinstance(shaped, TrainingRewardWrapper)
        and type(build_training_env("highway-v0", config, TrainingReward())) is HighwayMultiAgentEnv
    )
    rng = np.random.default_rng(0)
    differs = 0
    for seed in (0, 1):
        shaped.reset(seed=seed)
        plain.reset(seed=seed)
        while plain.agents:
            actions = {a: int(rng.integers(5)) for a in plain.agents}
            _, rewards, _, _, infos = shaped.step(actions)
            _, plain_rewards, _, _, plain_infos = plain.step(actions)
            assert rewards == plain_rewards
            for agent, info in infos.items():
                assert {k: v for k, v in info.items() if k != TRAINING_REWARD} == plain_infos[agent]
                assert info[TRAINING_REWARD] == shaping(plain, agent, plain_rewards[agent], plain_infos[agent])
                differs += info[TRAINING_REWARD] != rewards[agent]
    assert differs > 0
