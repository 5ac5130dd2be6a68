"""The multi-agent env's own mechanics on the default scenario (highway-v0): infos, episode ends, spawn-crash flags,
config merging and unknown ids. What every scenario passes is tests/scenario_checks.py's contract; highway-v0's
reference reward and contract are in tests/test_scenario_highway.py."""

from __future__ import annotations

import pytest

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import make_env


def test_infos_and_episode_end():
    env = make_env(config={"vehicles_count": 4, "vehicles_density": 1, "duration": 5})
    _, infos = env.reset(seed=0)
    for info in infos.values():
        assert {"speed", "crashed", "spawn_crash", "distance", "lane", "right_lane", "on_road"} <= set(info)
    last = None
    while env.agents:
        last = env.step(dict.fromkeys(env.agents, 1))
    _, _, terminations, truncations, infos = last
    for agent, info in infos.items():
        assert info["distance"] > 20  # about 25 m/s for up to 5 s
        assert terminations[agent] or truncations[agent]
    assert env.core.time >= 5


def test_spawn_crashes_are_flagged():
    flagged = 0
    env = make_env(config={"vehicles_density": 5})
    for seed in range(15):
        env.reset(seed=seed)
        _, _, terminations, _, infos = env.step(dict.fromkeys(env.agents, 4))
        for agent, info in infos.items():
            assert info["spawn_crash"] == (terminations[agent] and info["crashed"])
            flagged += info["spawn_crash"]
        if env.agents:
            _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 4))
            assert not any(info["spawn_crash"] for info in infos.values())
    assert flagged > 0


def test_nested_config_is_merged_not_replaced():
    env = make_env(config={"observation": {"vehicles_count": 7}})
    assert env.observation_space("agent_0").shape == (7, 6)  # the paper's six features are kept
    assert env.core.config["observation"]["observation_config"]["features"][-1] == "cos_h"
    assert len(env.possible_agents) == 3 and env.core.config["vehicles_density"] == 5


def test_unknown_env_id():
    with pytest.raises(ConfigError, match=r"unknown env id 'highway-v1'.*accepted: highway-v0, highway-fast-v0"):
        make_env("highway-v1")
