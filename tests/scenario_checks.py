"""What every N-agent scenario must pass: :class:`ScenarioContract`, subclassed by the per-scenario test modules."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable
from typing import Any, ClassVar

import gymnasium
import numpy as np
import pytest
from highway_env import utils
from pettingzoo.test import parallel_api_test, parallel_seed_test

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, make_env
from ind_sb3.envs.scenarios import scenario_class, validate_env_config
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import model_kwargs
from ind_sb3.learners.training import train

from .conftest import stock_single_agent_config
from .helpers import FAST_HYPERPARAMS, LIBRARY_CLASSES, state_dicts_equal

#: Reference reward of one agent: (env, controlled vehicle index, that agent's action) -> reward.
ReferenceReward = Callable[[HighwayMultiAgentEnv, int, int], float]

N_ACTIONS = 5  # the discrete meta-actions: LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER


def vehicle_state(vehicle: Any) -> tuple:
    """Everything the simulation evolves about a vehicle, as exact bytes and values."""
    return (
        type(vehicle).__name__,
        vehicle.position.tobytes(),
        float(vehicle.heading),
        float(vehicle.speed),
        vehicle.lane_index,
        bool(vehicle.crashed),
    )


def scene(core: Any) -> list[tuple]:
    """The state of every vehicle on the road of an unwrapped highway-env env, in road order."""
    return [vehicle_state(v) for v in core.road.vehicles]


def one_agent_trajectory(env: Any, stock: bool, seed: int, actions: Iterable[int]) -> list[tuple]:
    """(scene, observation, reward, terminated, truncated) from the reset on, until the episode ends.

    ``env`` is ind_sb3's env (``stock=False``) or the stock gymnasium env; truncation is reported as ind_sb3 does,
    only for an agent that is not terminated.
    """
    obs, _ = env.reset(seed=seed)
    core = env.unwrapped if stock else env.core
    steps = [(scene(core), (obs if stock else obs["agent_0"]).tobytes(), None, False, False)]
    for action in actions:
        if stock:
            obs, reward, terminated, truncated, _ = env.step(action)
        else:
            observations, rewards, terminations, truncations, _ = env.step({"agent_0": action})
            obs, reward, terminated, truncated = (
                observations["agent_0"],
                rewards["agent_0"],
                terminations["agent_0"],
                truncations["agent_0"],
            )
        steps.append((scene(core), obs.tobytes(), reward, terminated, truncated and not terminated))
        if terminated or truncated:
            break
    return steps


class ScenarioContract:
    """Tests every scenario passes; a subclass named ``Test...`` sets the class attributes below."""

    env_id: ClassVar[str] = ""
    #: Agents for the multi-agent checks (several, fewer than the scenario's slots).
    agents: ClassVar[int] = 4
    #: The scenario's reward written out independently from highway-env's definition.
    reference_reward: ClassVar[ReferenceReward]
    #: (algorithm, timesteps) of the one-agent training checks against SB3's own ``learn()``.
    training_checks: ClassVar[tuple[tuple[str, int], ...]] = (("dqn", 100),)
    #: Scenario-specific bad configs and a part of the one-line error each must raise.
    bad_configs: ClassVar[tuple[tuple[dict[str, Any], str], ...]] = ()

    def test_pettingzoo_api(self):
        parallel_api_test(make_env(self.env_id, config={"controlled_vehicles": self.agents}), num_cycles=30)

    def test_pettingzoo_seed(self):
        parallel_seed_test(lambda: make_env(self.env_id, config={"controlled_vehicles": 3}), num_cycles=15)

    def test_one_agent_equals_stock(self):
        """One agent: the scenes, observations, rewards and terminations of the stock env, step by step."""
        env = make_env(self.env_id, config={"controlled_vehicles": 1})
        stock = gymnasium.make(self.env_id, config=stock_single_agent_config(env.env_config))
        rng = np.random.default_rng(7)
        steps = 0
        for seed in (0, 1, 2, 3):
            actions = [int(a) for a in rng.integers(N_ACTIONS, size=100)]
            ours = one_agent_trajectory(env, False, seed, actions)
            assert ours == one_agent_trajectory(stock, True, seed, actions)
            assert env.agents == []
            steps += len(ours) - 1
        assert steps > 15

    def test_fast_observation_and_simulation_change_nothing(self):
        """``fast_observation`` / ``fast_simulation`` on and off: the same scenes, observations and signals."""
        config = {"controlled_vehicles": self.agents + 1}
        fast = make_env(self.env_id, config=config)
        slow = make_env(self.env_id, config=config, fast_observation=False, fast_simulation=False)
        rng = np.random.default_rng(11)
        for seed in (0, 1):
            results = [fast.reset(seed=seed), slow.reset(seed=seed)]
            while True:
                (obs_f, *signals_f), (obs_s, *signals_s) = results
                assert scene(fast.core) == scene(slow.core)
                assert obs_f.keys() == obs_s.keys()
                assert all(np.array_equal(obs_f[a], obs_s[a]) for a in obs_f)
                assert signals_f == signals_s
                if not fast.agents:
                    break
                actions = {a: int(rng.integers(N_ACTIONS)) for a in fast.agents}
                results = [fast.step(actions), slow.step(actions)]
            assert not slow.agents

    def test_every_agent_gets_its_own_reference_reward(self):
        """Each reward is the reference for the agent's own vehicle and action, also after others crashed."""
        env = make_env(self.env_id, config={"controlled_vehicles": self.agents})
        rng = np.random.default_rng(5)
        checked = after_crash = 0
        for seed in range(5):
            env.reset(seed=seed)
            while env.agents:
                actions = {a: int(rng.integers(N_ACTIONS)) for a in env.agents}
                crashed_before = {
                    a for a, v in zip(env.possible_agents, env.core.controlled_vehicles, strict=True) if v.crashed
                }
                _, rewards, terminations, _, infos = env.step(actions)
                for agent, reward in rewards.items():
                    index = env.possible_agents.index(agent)
                    expected = type(self).reference_reward(env, index, actions[agent])
                    assert reward == pytest.approx(expected, abs=1e-12), (seed, agent)
                    assert infos[agent]["crashed"] == env.core.controlled_vehicles[index].crashed
                    if infos[agent]["crashed"]:
                        assert terminations[agent]
                    checked += 1
                    after_crash += bool(crashed_before - {agent})
        assert checked > 100 and after_crash > 5

    def test_every_slot_spawns_apart(self):
        """All the slots: agents on distinct places, no two vehicles' rectangles touching, nobody crashed."""
        slots = scenario_class(self.env_id).spawn_slots
        env = make_env(self.env_id, config={"controlled_vehicles": len(slots)})
        for seed in range(30):
            env.reset(seed=seed)
            controlled = env.core.controlled_vehicles
            assert len({v.position.tobytes() for v in controlled}) == len(slots)
            assert all(v in env.core.road.vehicles for v in controlled)
            for a, b in itertools.combinations(env.core.road.vehicles, 2):
                touching, _, _ = utils.are_polygons_intersecting(a.polygon(), b.polygon(), np.zeros(2), np.zeros(2))
                assert not touching, (seed, a, b)
            assert not any(v.crashed for v in env.core.road.vehicles)
        slot_lanes = [slot.lane_index for slot in slots]
        assert [v.lane_index for v in env.core.controlled_vehicles] == slot_lanes
        with pytest.raises(ConfigError) as info:
            validate_env_config(self.env_id, {"controlled_vehicles": len(slots) + 1})
        message = (
            f"controlled_vehicles must be 1 to {len(slots)} on {self.env_id} (its spawn slots), got {len(slots) + 1}"
        )
        assert str(info.value) == message

    def test_bad_config_is_a_one_line_error(self):
        for config, message in self.bad_configs:
            with pytest.raises(ConfigError) as info:
                validate_env_config(self.env_id, config)
            assert message in str(info.value) and "\n" not in str(info.value)

    @pytest.mark.usefixtures("one_torch_thread")
    def test_one_agent_training_is_sb3_learn_on_stock(self):
        """The coordinator with one agent computes exactly what SB3's ``learn()`` computes on the stock env
        (``tests/test_coordinator.py``'s check on highway-v0), for each of :attr:`training_checks`."""
        for algo, timesteps in self.training_checks:
            exp = load_experiment(
                base={
                    "name": "t",
                    "env_id": self.env_id,
                    "env": {"controlled_vehicles": 1},
                    "algo": algo,
                    "seed": 3,
                    "hyperparams": FAST_HYPERPARAMS,
                    "timesteps": timesteps,
                }
            )
            result = train(exp)
            ours = result.models["agent_0"]
            assert result.progress.episodes >= 3  # episodes ended and the env was reset

            stock_env = gymnasium.make(self.env_id, config=stock_single_agent_config(exp.env))
            algo_class, policy = LIBRARY_CLASSES[algo]
            stock = algo_class(
                policy, stock_env, seed=exp.seed, device="cpu", **model_kwargs(algo, FAST_HYPERPARAMS[algo])
            )
            stock.learn(total_timesteps=timesteps)
            assert ours.num_timesteps == stock.num_timesteps, algo
            assert ours._n_updates == stock._n_updates > 0, algo
            assert state_dicts_equal(ours.policy, stock.policy), algo
