"""The env's reset with the fast observation: no stock observation thrown away, same results as the stock one."""

from __future__ import annotations

import numpy as np
from highway_env.envs.common.observation import KinematicObservation

from ind_sb3.envs.multi_agent import make_env

from .helpers import assert_same, assert_same_rng, assert_same_traffic


def test_shuffled_order_matches_the_stock_observation_env():
    """``order="shuffled"`` draws from the env RNG at every observation: the fast env must draw as often as the
    stock-observation env (the reset's own stock observation used to draw a second time)."""
    config = {"observation": {"type": "Kinematics", "order": "shuffled"}, "vehicles_count": 8}
    fast, stock = make_env(config=config), make_env(config=config, fast_observation=False)
    rng = np.random.default_rng(4)
    for seed in (1, None, 2, None):
        obs_f, info_f = fast.reset(seed=seed)
        obs_s, info_s = stock.reset(seed=seed)
        assert_same(obs_f, obs_s, f"reset {seed}")
        assert_same(info_f, info_s, f"reset {seed} info")
        assert_same_rng(fast.core, stock.core)
        for t in range(6):
            if not fast.agents:
                break
            actions = {agent: int(rng.integers(0, 5)) for agent in fast.agents}
            assert_same(fast.step(actions), stock.step(actions), f"seed {seed} step {t}")
            assert_same_traffic(fast.core, stock.core, f"seed {seed} step {t}")
        assert_same_rng(fast.core, stock.core)


def test_fast_env_computes_no_stock_observation(monkeypatch):
    calls = []
    stock_observe = KinematicObservation.observe

    def counting(self):
        calls.append(1)
        return stock_observe(self)

    monkeypatch.setattr(KinematicObservation, "observe", counting)
    fast = make_env()
    calls.clear()  # gymnasium.make resets highway-env once, before ind_sb3 can step in
    fast.reset(seed=0)
    fast.step(dict.fromkeys(fast.agents, 1))
    fast.reset()
    assert calls == []
    stock = make_env(fast_observation=False)
    calls.clear()
    stock.reset(seed=0)
    assert len(calls) == 3  # one per agent


def test_reset_leaves_the_highway_env_instance_unpatched():
    """Nothing of the reset's stand-in stays behind: highway-env's own observation still works afterwards."""
    env = make_env()
    obs, _ = env.reset(seed=3)
    assert "define_spaces" not in vars(env.core)
    assert "observe" not in vars(env.core.observation_type)
    stock_obs = env.core.observation_type.observe()
    for i, agent in enumerate(env.possible_agents):
        assert stock_obs[i].tobytes() == obs[agent].tobytes()
