"""Shared fixtures: small, fast env configs (the paper's observation and actions, fewer vehicles, short episodes)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import torch

from .helpers import PROJECT_ROOT as PROJECT_ROOT  # the scenario tests import it from here

SMALL_ENV: dict[str, Any] = {"vehicles_count": 6, "duration": 12}


def stock_single_agent_config(env_config: dict[str, Any]) -> dict[str, Any]:
    """The highway-env config of the stock single-agent env equal to ind_sb3's one-agent env."""
    config = dict(env_config)
    config["observation"] = dict(env_config["observation"])
    config["action"] = dict(env_config["action"])
    return config


@pytest.fixture
def small_env_config() -> dict[str, Any]:
    return dict(SMALL_ENV)


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """One torch intra-op thread: bit-for-bit comparisons need the same count on both sides, and tiny networks on a
    busy machine lose more to thread contention than they gain."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def start_run_until_episodes(out: Path, args: list[str], episodes: int = 3) -> tuple[subprocess.Popen, Path]:
    """Start ``python -m ind_sb3.run ARGS --episodes 10000 --out OUT`` and wait until ``episodes`` shared episodes
    of its 3 agents are in its episodes.csv; return the process and that file."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ind_sb3.run", *args, "--episodes", "10000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(out.glob("*/episodes.csv"))
        if found and len(found[0].read_text().splitlines()) > 3 * episodes:  # header + 3 agents x episodes
            return proc, found[0]
        time.sleep(0.2)
    raise AssertionError(f"no {episodes} episodes written: {proc.communicate()}")


def assert_same_episodes(env_a: Any, env_b: Any, seeds: list[int], n_actions: int) -> int:
    """Drive two multi-agent envs with the same seeded random actions; every returned value must be equal.

    :return: the number of steps compared
    """
    import numpy as np

    rng = np.random.default_rng(0)
    steps = 0
    for seed in seeds:
        obs_a, _ = env_a.reset(seed=seed)
        obs_b, _ = env_b.reset(seed=seed)
        assert obs_a.keys() == obs_b.keys() and all(np.array_equal(obs_a[a], obs_b[a]) for a in obs_a)
        while env_a.agents:
            actions = {agent: int(rng.integers(n_actions)) for agent in env_a.agents}
            result_a, result_b = env_a.step(actions), env_b.step(actions)
            steps += 1
            assert all(np.array_equal(result_a[0][a], result_b[0][a]) for a in result_a[0])
            assert result_a[1:] == result_b[1:]  # rewards, terminations, truncations, infos
            assert env_a.agents == env_b.agents
        assert not env_b.agents
    return steps


def check_scenario_env(env_id: str, config: dict[str, Any], num_cycles: int, seeds: list[int]) -> None:
    """PettingZoo's API and seed tests, and the same episodes with ind_sb3's fast paths on and off."""
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from ind_sb3.envs.multi_agent import make_env

    parallel_api_test(make_env(env_id, config=config), num_cycles=num_cycles)
    parallel_seed_test(lambda: make_env(env_id, config=config), num_cycles=num_cycles // 2)
    fast = make_env(env_id, config=config, fast_observation=True, fast_simulation=True)
    stock = make_env(env_id, config=config, fast_observation=False, fast_simulation=False)
    assert assert_same_episodes(fast, stock, seeds, n_actions=int(fast.action_space("agent_0").n)) > 10
    # A deep copy of the highway-env env (which highway-env supports) spawns on its own road, not the original's.
    import copy

    vehicles = list(fast.core.road.vehicles)
    copied = copy.deepcopy(fast.core)
    copied.reset(seed=seeds[0])
    assert fast.core.road.vehicles == vehicles
    assert all(v.road is copied.road and v in copied.road.vehicles for v in copied.controlled_vehicles)


def compare_with_stock(
    env: Any, stock: Any, seeds: list[int], choose: Callable[[], int], to_stock: Callable[[int], Any] = int
) -> list[dict[str, Any]]:
    """Step ind_sb3's one-agent env and the stock env alike; observations, rewards and ends must be equal.

    :param choose: the next action of the agent
    :param to_stock: the stock env's form of that action
    :return: the agent's last info of every episode
    """
    import numpy as np

    last_infos = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        stock_obs, _ = stock.reset(seed=seed)
        assert np.array_equal(obs["agent_0"], stock_obs)
        done = False
        while not done:
            action = choose()
            obs, rewards, terminations, truncations, infos = env.step({"agent_0": action})
            stock_obs, reward, terminated, truncated, _ = stock.step(to_stock(action))
            assert np.array_equal(obs["agent_0"], stock_obs)
            assert rewards["agent_0"] == reward
            assert terminations["agent_0"] == terminated
            assert truncations["agent_0"] == (truncated and not terminated)
            done = terminated or truncated
            assert (env.agents == []) == done
        last_infos.append(infos["agent_0"])
    return last_infos
