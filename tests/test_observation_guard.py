"""The fast Kinematics observation guards itself against a highway-env whose reproduced code changed."""

from __future__ import annotations

import numpy as np
import pytest

from ind_sb3.envs import observation
from ind_sb3.envs.multi_agent import make_env


def test_the_installed_highway_env_is_the_reproduced_release():
    assert observation.source_problems() == []


def test_a_changed_highway_env_function_makes_the_observer_warn_and_use_the_stock_code(monkeypatch):
    monkeypatch.setitem(observation._STOCK_DIGESTS, "Vehicle.to_dict", "0" * 16)  # as if the source had changed
    monkeypatch.setattr(observation, "_source_problems", None)
    with pytest.warns(RuntimeWarning, match=r"Vehicle\.to_dict differs from highway-env 1\.12\.1"):
        env = make_env(config={"controlled_vehicles": 2, "vehicles_count": 6})
    assert env._observer is not None and env._observer._stock_only
    stock = make_env(config={"controlled_vehicles": 2, "vehicles_count": 6}, fast_observation=False)
    ours_obs, _ = env.reset(seed=3)
    stock_obs, _ = stock.reset(seed=3)
    for _ in range(4):
        for agent in stock_obs:
            np.testing.assert_array_equal(ours_obs[agent], stock_obs[agent])
        actions = dict.fromkeys(env.agents, 3)
        ours_obs = env.step(actions)[0]
        stock_obs = stock.step(actions)[0]
