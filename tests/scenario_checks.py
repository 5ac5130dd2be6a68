"""What every N-agent scenario must pass: :class:`ScenarioContract`, subclassed by each ``tests/test_scenario_*.py``.

A scenario's test module writes out the scenario's signals independently of ind_sb3 and highway-env (reference
reward, termination and success per agent), sets the class attributes where the scenario differs (config, agents,
action sampling, the stock env of the one-agent comparison, spawn places, bad configs, training checks) and keeps
only the tests that are the scenario's own (traffic, routes, success scenes, baselines).
"""

from __future__ import annotations

import copy
import itertools
import math
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
import pytest
import yaml
from highway_env import utils
from pettingzoo.test import parallel_api_test, parallel_seed_test
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, make_env
from ind_sb3.envs.scenarios import scenario_class, validate_env_config
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.agents import model_kwargs
from ind_sb3.learners.training import train

from .helpers import FAST_HYPERPARAMS, LIBRARY_CLASSES, PROJECT_ROOT, state_dicts_equal, stock_single_agent_config

#: Reference reward of one agent: (env, controlled vehicle index, that agent's action) -> reward. A scenario whose
#: reward has no action term (the intersection's) ignores the action.
ReferenceReward = Callable[[HighwayMultiAgentEnv, int, Any], float]
#: Reference termination of one agent: (env, controlled vehicle index) -> terminated.
ReferenceTerminated = Callable[[HighwayMultiAgentEnv, int], bool]
#: Reference success of one agent whose episode just ended: (env, index, terminated, truncated) -> success.
ReferenceSuccess = Callable[[HighwayMultiAgentEnv, int, bool, bool], bool]

#: Configs every scenario refuses with a one-line error (validate_env_config's common checks), and a part of it.
COMMON_BAD_CONFIGS: tuple[tuple[dict[str, Any], str], ...] = (
    ({"controlled_vehicles": 0}, "controlled_vehicles (agents) must be an integer >= 1"),
    ({"duration": 0}, "duration must be a number >= 1"),
    ({"observation": {"type": "OccupancyGrid"}}, "observation.type must be 'Kinematics'"),
    ({"observation": {"vehicle_count": 3}}, "unknown observation key 'vehicle_count' (did you mean 'vehicles_count'"),
    ({"observation": {"features": ["presence", "cosh"]}}, "unknown observation feature 'cosh'"),
)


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


def one_agent_trajectory(
    env: Any, stock: bool, seed: int, actions: Iterable[int], scene_of: Callable[[Any], list[tuple]] = scene
) -> list[tuple]:
    """(scene, observation, reward, terminated, truncated) from the reset on, until the episode ends.

    ``env`` is ind_sb3's env (``stock=False``) or the stock gymnasium env; truncation is reported as ind_sb3 does,
    only for an agent that is not terminated. ind_sb3's env must have its agent until, and only until, the end.

    :param scene_of: the scene of the unwrapped env after each step
    """
    obs, _ = env.reset(seed=seed)
    core = env.unwrapped if stock else env.core
    steps = [(scene_of(core), (obs if stock else obs["agent_0"]).tobytes(), None, False, False)]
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
            assert (env.agents == []) == (terminated or truncated)
        steps.append((scene_of(core), obs.tobytes(), reward, terminated, truncated and not terminated))
        if terminated or truncated:
            break
    return steps


def end_kind(terminated: bool, truncated: bool, crashed: bool) -> str:
    """How an agent's episode ended: ``crash``, ``terminal`` (arrived, passed the merge, left the road...),
    ``time limit``, or ``none`` (not ended)."""
    if crashed:
        return "crash"
    return "terminal" if terminated else "time limit" if truncated else "none"


def n_actions(env: HighwayMultiAgentEnv) -> int:
    """The number of discrete actions of every agent."""
    return int(env.action_space(env.possible_agents[0]).n)


def crashed_terminates(env: HighwayMultiAgentEnv, index: int) -> bool:
    """highway-env's default termination (``HighwayEnv._is_terminated``): a crash, or off-road if asked."""
    vehicle = env.core.controlled_vehicles[index]
    return bool(vehicle.crashed) or (bool(env.core.config.get("offroad_terminal")) and not vehicle.on_road)


def survives_to_the_time_limit(env: HighwayMultiAgentEnv, index: int, terminated: bool, truncated: bool) -> bool:
    """The default success: driving, uncrashed, when the time limit stops the episode."""
    return truncated and not env.core.controlled_vehicles[index].crashed


class ScenarioContract:
    """Tests every scenario passes; a subclass named ``Test...`` sets the class attributes below.

    :attr:`env_id`, :attr:`reference_reward` and :attr:`experiment_yaml` have no default; the others hold for a
    scenario with discrete meta-actions, highway-env's termination and success, and spawn slots.
    """

    env_id: ClassVar[str] = ""
    #: Config deltas of every check over the scenario's defaults (fewer vehicles, shorter episodes: seconds a test).
    base_config: ClassVar[Mapping[str, Any]] = {}
    #: Agents for the multi-agent checks (several, fewer than the scenario takes).
    agents: ClassVar[int] = 4
    #: Probabilities of the discrete actions in the random episodes (None: uniform).
    action_weights: ClassVar[tuple[float, ...] | None] = None
    #: The scenario's reward written out independently from highway-env's definition.
    reference_reward: ClassVar[ReferenceReward]
    #: The scenario's termination of one agent, written out likewise.
    reference_terminated: ClassVar[ReferenceTerminated] = staticmethod(crashed_terminates)
    #: The scenario's success of one agent, written out likewise.
    reference_success: ClassVar[ReferenceSuccess] = staticmethod(survives_to_the_time_limit)
    #: Tolerance of the reward comparison (highway-env may compute a term in float32).
    reward_tolerance: ClassVar[float] = 1e-12
    #: (kind of end, least number of rewards checked after another agent's episode ended so; see :func:`end_kind`).
    rewards_after_other_ends: ClassVar[tuple[tuple[str, int], ...]] = (("crash", 6),)
    #: Seeds of the reward check.
    reward_seeds: ClassVar[int] = 5
    #: Seeds of the one-agent comparison with the stock env (an episode each, of up to 100 random actions).
    stock_seeds: ClassVar[tuple[int, ...]] = (0, 1, 2, 3)
    #: Least number of steps the one-agent comparison covers.
    stock_steps: ClassVar[int] = 16
    #: Kinds of end the one-agent comparison's episodes must include (see :func:`end_kind`).
    stock_ends: ClassVar[frozenset[str]] = frozenset()
    #: Cycles of PettingZoo's API test (its seed test runs half as many).
    pettingzoo_cycles: ClassVar[int] = 30
    #: Agents of the spawn check when the scenario sets no maximum (:meth:`most_agents` is None).
    spawn_agents: ClassVar[int] = 4
    #: Config deltas of the spawn check only (over :attr:`base_config`).
    spawn_config: ClassVar[Mapping[str, Any]] = {}
    #: Seeds of the spawn check.
    spawn_seeds: ClassVar[int] = 30
    #: Least distance between two controlled vehicles' centres at the start [m] (0: only no rectangles touch).
    agent_spacing: ClassVar[float] = 0.0
    #: Least distance from a controlled vehicle's centre to a traffic vehicle's at the start [m].
    traffic_clearance: ClassVar[float] = 0.0
    #: Scenario-specific bad configs and a part of the one-line error each must raise (besides the common ones).
    bad_configs: ClassVar[tuple[tuple[dict[str, Any], str], ...]] = ()
    #: The scenario's experiment under ``experiments/``, whose env must be the scenario's defaults.
    experiment_yaml: ClassVar[str] = ""
    #: (algorithm, timesteps) of the one-agent training checks against SB3's own ``learn()``, one test each; an
    #: algorithm written ``name:key=value`` sets one hyperparameter over :data:`FAST_HYPERPARAMS` (e.g.
    #: ``dqn:n_steps=3``, DQN with n-step returns).
    training_checks: ClassVar[tuple[tuple[str, int], ...]] = (("dqn", 100),)

    # ---- hooks -----------------------------------------------------------------------------------------------

    def make_stock_env(self, env_config: Mapping[str, Any]) -> gymnasium.Env:
        """The stock single-agent env equal to ind_sb3's one-agent env of the full ``env_config``, taking the
        same actions."""
        return gymnasium.make(self.env_id, config=stock_single_agent_config(dict(env_config)))

    def stock_scene(self, core: Any) -> list[tuple]:
        """The stock env's scene after a step as ind_sb3's env leaves it (default: :func:`scene`, the same)."""
        return scene(core)

    def arrange(self, env: HighwayMultiAgentEnv, seed: int) -> None:
        """Change the scene of the reward check after its reset with ``seed`` (default: nothing)."""

    def most_agents(self) -> int | None:
        """The most agents the config accepts (None: no limit); by default one per spawn slot."""
        return len(scenario_class(self.env_id).spawn_slots) or None

    def too_many_agents_error(self, n: int) -> str:
        """The whole error of a config with ``n`` agents, one more than :meth:`most_agents`."""
        return f"controlled_vehicles must be 1 to {n - 1} on {self.env_id} (its spawn slots), got {n}"

    def spawn_lanes(self, n: int) -> list[tuple] | None:
        """The lane each of ``n`` agents starts on, in agent order (None: drawn at random); by default the slots'."""
        slots = scenario_class(self.env_id).spawn_slots
        return [slot.lane_index for slot in slots[:n]] if slots else None

    def random_action(self, rng: np.random.Generator, n: int) -> int:
        """One of ``n`` discrete actions, drawn with :attr:`action_weights`."""
        if self.action_weights is None:
            return int(rng.integers(n))
        return int(rng.choice(n, p=self.action_weights))

    def make(self, agents: int, **kwargs: Any) -> HighwayMultiAgentEnv:
        """ind_sb3's env of the scenario with :attr:`base_config` and ``agents`` agents."""
        return make_env(self.env_id, config={**self.base_config, "controlled_vehicles": agents}, **kwargs)

    def pytest_generate_tests(self, metafunc: pytest.Metafunc) -> None:
        if {"algo", "timesteps"} <= set(metafunc.fixturenames):
            metafunc.parametrize(("algo", "timesteps"), self.training_checks)

    # ---- the checks ------------------------------------------------------------------------------------------

    def test_pettingzoo_api(self):
        parallel_api_test(self.make(self.agents), num_cycles=self.pettingzoo_cycles)

    def test_pettingzoo_seed(self):
        parallel_seed_test(lambda: self.make(3), num_cycles=self.pettingzoo_cycles // 2)

    @pytest.mark.parametrize("fast", [True, False])
    def test_one_agent_equals_stock(self, fast: bool):
        """One agent: the scenes, observations, rewards and terminations of the stock env, step by step, with
        ind_sb3's fast observation and simulation and without."""
        env = self.make(1, fast_observation=fast, fast_simulation=fast)
        stock = self.make_stock_env(env.env_config)
        rng = np.random.default_rng(7)
        steps, ends = 0, set()
        for seed in self.stock_seeds:
            actions = [self.random_action(rng, n_actions(env)) for _ in range(100)]
            ours = one_agent_trajectory(env, False, seed, actions)
            assert ours == one_agent_trajectory(stock, True, seed, actions, self.stock_scene)
            assert env.agents == []
            steps += len(ours) - 1
            ends.add(end_kind(*ours[-1][3:], env.core.controlled_vehicles[0].crashed))
        assert steps >= self.stock_steps
        assert self.stock_ends <= ends

    def test_fast_observation_and_simulation_change_nothing(self):
        """``fast_observation`` / ``fast_simulation`` on and off: the same scenes, observations and signals."""
        fast = self.make(self.agents + 1)
        slow = self.make(self.agents + 1, fast_observation=False, fast_simulation=False)
        rng = np.random.default_rng(11)
        steps = 0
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
                actions = {a: self.random_action(rng, n_actions(fast)) for a in fast.agents}
                results = [fast.step(actions), slow.step(actions)]
                steps += 1
            assert not slow.agents
        assert steps > 10

    def test_a_deep_copy_spawns_on_its_own_road(self):
        """A deep copy of the highway-env env (which highway-env supports) spawns on its own road, not the
        original's: the N-agent spawning is bound to the env it was copied with."""
        env = self.make(self.agents)
        env.reset(seed=0)
        vehicles = list(env.core.road.vehicles)
        copied = copy.deepcopy(env.core)
        copied.reset(seed=1)
        assert env.core.road.vehicles == vehicles
        assert len(copied.controlled_vehicles) == self.agents
        assert all(v.road is copied.road and v in copied.road.vehicles for v in copied.controlled_vehicles)

    def test_every_agent_gets_its_own_reference_signals(self):
        """Each agent's reward, termination, crash flag and success are the references for its own vehicle and
        action, also after other agents' episodes ended (a crash, or a scenario's own end)."""
        cls = type(self)
        env = self.make(self.agents)
        rng = np.random.default_rng(5)
        checked: set[str] = set()
        after_other_ends: Counter[str] = Counter()
        for seed in range(self.reward_seeds):
            env.reset(seed=seed)
            self.arrange(env, seed)
            ended: dict[str, str] = {}
            while env.agents:
                actions = {a: self.random_action(rng, n_actions(env)) for a in env.agents}
                _, rewards, terminations, truncations, infos = env.step(actions)
                for agent, reward in rewards.items():
                    index = env.possible_agents.index(agent)
                    vehicle = env.core.controlled_vehicles[index]
                    expected = cls.reference_reward(env, index, actions[agent])
                    assert reward == pytest.approx(expected, abs=self.reward_tolerance), (seed, agent)
                    assert terminations[agent] == cls.reference_terminated(env, index), (seed, agent)
                    assert infos[agent]["crashed"] == vehicle.crashed
                    if terminations[agent] or truncations[agent]:
                        success = cls.reference_success(env, index, terminations[agent], truncations[agent])
                        assert infos[agent]["success"] == success, (seed, agent)
                    checked.add(agent)
                    after_other_ends.update(set(ended.values()))
                ended |= {a: end_kind(True, False, infos[a]["crashed"]) for a in rewards if terminations[a]}
        assert checked == set(env.possible_agents)
        assert all(after_other_ends[kind] >= least for kind, least in self.rewards_after_other_ends), after_other_ends

    def test_agents_spawn_apart(self):
        """As many agents as the scenario takes: each on its own place (its lane, where the scenario fixes it), on
        the road, no two vehicles' rectangles touching, nobody crashed; one agent more is a one-line error."""
        most = self.most_agents()
        n = self.spawn_agents if most is None else most
        env = make_env(self.env_id, config={**self.base_config, **self.spawn_config, "controlled_vehicles": n})
        for seed in range(self.spawn_seeds):
            env.reset(seed=seed)
            controlled = env.core.controlled_vehicles
            traffic = [v for v in env.core.road.vehicles if v not in controlled]
            assert len({v.position.tobytes() for v in controlled}) == n
            assert all(v in env.core.road.vehicles and v.on_road for v in controlled)
            for a, b in itertools.combinations(env.core.road.vehicles, 2):
                touching, _, _ = utils.are_polygons_intersecting(a.polygon(), b.polygon(), np.zeros(2), np.zeros(2))
                assert not touching, (seed, a, b)
            assert not any(v.crashed for v in env.core.road.vehicles)
            for a, b in itertools.combinations(controlled, 2):
                assert np.linalg.norm(a.position - b.position) >= self.agent_spacing, (seed, a, b)
            for a, b in itertools.product(controlled, traffic):
                assert np.linalg.norm(a.position - b.position) >= self.traffic_clearance, (seed, a, b)
            lanes = self.spawn_lanes(n)
            assert lanes is None or [v.lane_index for v in controlled] == lanes
        if most is None:
            assert validate_env_config(self.env_id, {"controlled_vehicles": n + 1})["controlled_vehicles"] == n + 1
        else:
            with pytest.raises(ConfigError) as info:
                validate_env_config(self.env_id, {"controlled_vehicles": n + 1})
            assert str(info.value) == self.too_many_agents_error(n + 1)

    def test_bad_config_is_a_one_line_error(self):
        """The common bad configs and the scenario's own, as an experiment (the env's and the learners' checks)."""
        for config, message in COMMON_BAD_CONFIGS + self.bad_configs:
            with pytest.raises(ConfigError) as info:
                load_experiment(base={"env_id": self.env_id, "env": config, "algo": "dqn", "episodes": 1})
            assert message in str(info.value) and "\n" not in str(info.value), config

    def test_experiment_yaml_is_the_scenario_default(self):
        exp = load_experiment(PROJECT_ROOT / "experiments" / self.experiment_yaml)
        assert exp.env_id == self.env_id and exp.env == validate_env_config(self.env_id, {})

    @pytest.mark.usefixtures("one_torch_thread")
    def test_one_agent_training_is_sb3_learn_on_stock(self, algo: str, timesteps: int):
        """The coordinator with one agent computes exactly what SB3's ``learn()`` computes on the stock env, for
        each of :attr:`training_checks`; and the weights moved (something was learned)."""
        algo, _, setting = algo.partition(":")
        hyperparams = dict(FAST_HYPERPARAMS)
        if setting:
            key, _, value = setting.partition("=")
            hyperparams[algo] = {**hyperparams[algo], key: yaml.safe_load(value)}
        exp = load_experiment(
            base={
                "name": "t",
                "env_id": self.env_id,
                "env": {**self.base_config, "controlled_vehicles": 1},
                "algo": algo,
                "seed": 3,
                "hyperparams": hyperparams,
                "timesteps": timesteps,
            }
        )
        result = train(exp)
        ours = result.models["agent_0"]
        assert result.progress.episodes >= 3  # episodes ended and the env was reset

        stock_env = self.make_stock_env(exp.env)
        algo_class, policy = LIBRARY_CLASSES[algo]
        kwargs = model_kwargs(algo, hyperparams[algo])
        stock = algo_class(policy, stock_env, seed=exp.seed, device="cpu", **kwargs)
        stock.learn(total_timesteps=timesteps)
        assert ours.num_timesteps == stock.num_timesteps
        if isinstance(ours, OnPolicyAlgorithm):  # it finishes its current rollout past the budget, as learn() does
            assert ours.num_timesteps == math.ceil(timesteps / ours.n_steps) * ours.n_steps
        assert ours._n_updates == stock._n_updates > 0
        assert state_dicts_equal(ours.policy, stock.policy)
        fresh = algo_class(policy, stock_env, seed=exp.seed, device="cpu", **kwargs)
        assert not state_dicts_equal(ours.policy, fresh.policy)
