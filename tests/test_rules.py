"""The rules as a layer: a PettingZoo wrapper with a typed config around an env that knows nothing of them."""

from __future__ import annotations

import ast
import inspect
import textwrap

import numpy as np
import pytest

from ind_sb3.config import ConfigError
from ind_sb3.envs import multi_agent
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, make_env
from ind_sb3.envs.rules import HeadwayRule, LaneChangeRule, RulesConfig, RulesWrapper

from .helpers import assert_same_episodes

RULES = {
    "lane_change_shield": True,
    "lane_change_shield_merges": True,
    "headway_shield": 3.0,
    "headway_shield_anticipate": True,
    "headway_shield_stop": True,
}
DENSE = {"vehicles_count": 15, "vehicles_density": 2, "duration": 12, "controlled_vehicles": 3}


def test_the_config_keys_read_as_typed_rules():
    assert RulesConfig.from_env({}) == RulesConfig() and not RulesConfig().any
    assert RulesConfig.from_env(RULES) == RulesConfig(LaneChangeRule(merges=True), HeadwayRule(3.0, True, True))
    assert RulesConfig.from_env({"headway_shield": 2}).headway == HeadwayRule(2.0)


def test_make_env_wraps_only_an_env_with_rules_and_the_wrapper_has_the_envs_attributes():
    bare = make_env(config=DENSE)
    assert type(bare) is HighwayMultiAgentEnv
    ruled = make_env(config={**DENSE, "headway_shield": 3.0})
    assert isinstance(ruled, RulesWrapper) and isinstance(ruled.unwrapped, HighwayMultiAgentEnv)
    assert ruled.possible_agents == bare.possible_agents and ruled.core is ruled.unwrapped.core
    assert ruled.observation_space("agent_0") == bare.observation_space("agent_0")
    _, infos = ruled.reset(seed=0)
    assert infos["agent_0"]["braked"] is False and "shielded" not in infos["agent_0"]
    assert ruled.agents == ruled.unwrapped.agents == ["agent_0", "agent_1", "agent_2"]


def test_the_env_knows_nothing_of_rules_or_baselines():
    """No name or string in the env class's code (docstrings aside) speaks of a rule or a baseline."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(HighwayMultiAgentEnv)))
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.body and isinstance(node.body[0], ast.Expr)
    }
    words = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name | ast.arg):
            words.add(node.id if isinstance(node, ast.Name) else node.arg)
        elif isinstance(node, ast.Attribute):
            words.add(node.attr)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            words.add(node.value)
    text = " ".join(words).lower()
    for word in ("shield", "headway", "braked", "stopped", "idm", "baseline", "rules"):
        assert word not in text, word


def test_every_rule_on_the_fast_and_the_stock_simulation_drive_alike():
    """With all the rules (the braking hook included), highway-env's own observation and simulation and ind_sb3's
    fast ones give the same episodes."""
    config = {**DENSE, **RULES}
    fast_env = make_env(config=config)
    stock_env = make_env(config=config, fast_observation=False, fast_simulation=False)
    assert assert_same_episodes(fast_env, stock_env, [0, 1, 2], 5) > 20


def test_the_rules_act_and_say_so_in_the_info():
    env = make_env(config={**DENSE, **RULES})
    acted = {"shielded": 0, "braked": 0, "stopped": 0}
    rng = np.random.default_rng(0)
    for seed in range(4):
        env.reset(seed=seed)
        while env.agents:
            _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
            for info in infos.values():
                for key in acted:
                    acted[key] += bool(info[key])
    assert all(count > 0 for count in acted.values()), acted


def test_rules_the_action_type_cannot_take_are_refused_in_one_line():
    lateral_off = {**DENSE, "lane_change_shield": True, "action": {"type": "DiscreteMetaAction", "lateral": False}}
    with pytest.raises(ConfigError, match=r"lane_change_shield needs DiscreteMetaAction's LANE_LEFT and LANE_RIGHT"):
        make_env(config=lateral_off)
    with pytest.raises(ConfigError, match=r"headway_shield needs action\.type 'DiscreteMetaAction'"):
        make_env("racetrack-v0", {"headway_shield": 3.0})


def test_no_rule_helper_is_left_in_the_env_module():
    for name in ("lane_change_is_safe", "headway_is_safe", "car_ahead_speed", "SAFE_LANE_CHANGE_GAP"):
        assert not hasattr(multi_agent, name), name
