"""``lane_change_shield``: a lane change into an unsafe gap is driven as IDLE, in training and evaluation alike."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import highway_config, make_env
from ind_sb3.envs.rules import SAFE_LANE_CHANGE_GAP, SAFE_LANE_CHANGE_TTC, lane_change_is_safe
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.experiment import experiment_record, load_experiment
from ind_sb3.results.hashes import config_hash

from .helpers import IDLE, place, replay_all_dense

LANE_LEFT = 0
SCENE = {"controlled_vehicles": 2, "vehicles_count": 0, "lanes_count": 3}


def scene(shield: bool, left_x: float, left_speed: float = 25.0):
    """agent_0 in lane 1 at x=100, 25 m/s; agent_1 in lane 0 (agent_0's left) at ``left_x``."""
    env = make_env("highway-v0", {**SCENE, "lane_change_shield": shield})
    env.reset(seed=0)
    me, other = env.core.controlled_vehicles
    place(me, 1, 100.0, 25.0)
    place(other, 0, left_x, left_speed)
    return env, me


def test_the_rule_refuses_close_or_closing_gaps_and_nothing_else():
    length = 5.0  # highway-env's vehicle length: gaps are bumper to bumper
    for left_x, left_speed, safe in [
        (100.0, 25.0, False),  # alongside
        (100.0 + length + SAFE_LANE_CHANGE_GAP - 0.5, 25.0, False),  # just ahead, too close
        (100.0 + length + SAFE_LANE_CHANGE_GAP + 0.5, 25.0, True),  # just far enough, same speed
        (100.0 + length + 20.0, 25.0 - 20.0 / SAFE_LANE_CHANGE_TTC - 1.0, False),  # 20 m ahead, braking hard
        (100.0 + length + 20.0, 25.0 - 20.0 / SAFE_LANE_CHANGE_TTC + 1.0, True),
        (100.0 - length - 30.0, 25.0 + 30.0 / SAFE_LANE_CHANGE_TTC + 1.0, False),  # 30 m behind, much faster
        (100.0 - length - 30.0, 25.0 + 5.0, True),
        (100.0 - length - 30.0, 20.0, True),
    ]:
        env, me = scene(True, left_x, left_speed)
        assert lane_change_is_safe(env.core, me, "left") is safe, (left_x, left_speed)
        assert lane_change_is_safe(env.core, me, "right")  # lane 2 is empty
        env.close()
    env, me = scene(True, 100.0)
    assert lane_change_is_safe(env.core, env.core.controlled_vehicles[1], "left")  # lane 0: the edge, a no-op
    env.close()


@pytest.mark.parametrize("shield", [False, True])
def test_a_shielded_lane_change_is_driven_as_idle(shield):
    env, me = scene(shield, 100.0)  # a car alongside on the left
    _, _, _, _, infos = env.step({"agent_0": LANE_LEFT, "agent_1": IDLE})
    if shield:
        assert me.lane_index[2] == 1 and me.target_lane_index[2] == 1 and not me.crashed
        assert infos["agent_0"]["shielded"] and not infos["agent_1"]["shielded"]
    else:  # highway-env itself steers into it
        assert me.target_lane_index[2] == 0 and "shielded" not in infos["agent_0"]
    env.close()
    # Where the gap is safe, the shield lets the lane change through.
    env, me = scene(True, 40.0, 25.0)
    _, _, _, _, infos = env.step({"agent_0": LANE_LEFT, "agent_1": IDLE})
    assert me.lane_index[2] == 0 and not infos["agent_0"]["shielded"]
    env.reset(seed=0)
    assert not any(info["shielded"] for info in env.reset(seed=0)[1].values())
    env.close()


def test_the_key_is_validated_and_left_out_until_given():
    full = validate_env_config("highway-v0", {})
    assert "lane_change_shield" not in full  # configs and hashes written before the key are unchanged
    shielded = validate_env_config("highway-v0", {"lane_change_shield": True})
    assert shielded["lane_change_shield"] is True
    assert "lane_change_shield" not in highway_config(shielded)  # highway-env never sees it
    with pytest.raises(ConfigError, match="lane_change_shield must be true or false, got 'yes'"):
        validate_env_config("highway-v0", {"lane_change_shield": "yes"})
    with pytest.raises(ConfigError, match=r"lane_change_shield needs action\.type 'DiscreteMetaAction'"):
        validate_env_config("racetrack-v0", {"lane_change_shield": True})  # its actions steer
    with pytest.raises(ConfigError, match="unknown highway-v0 config key 'lane_change_shields'"):
        validate_env_config("highway-v0", {"lane_change_shields": True})


def test_a_shielded_experiment_hashes_differently(tmp_path):
    path = tmp_path / "e.yaml"
    path.write_text("name: e\nepisodes: 5\nenv:\n  vehicles_density: 1\n")
    plain = load_experiment(path)
    path.write_text("name: e\nepisodes: 5\nenv:\n  vehicles_density: 1\n  lane_change_shield: false\n")
    off = load_experiment(path)
    path.write_text("name: e\nepisodes: 5\nenv:\n  vehicles_density: 1\n  lane_change_shield: true\n")
    on = load_experiment(path)
    assert "lane_change_shield" not in off.env and on.env["lane_change_shield"] is True
    assert config_hash(experiment_record(plain)) == config_hash(experiment_record(off))
    assert config_hash(experiment_record(plain)) != config_hash(experiment_record(on))


def test_the_committed_shield_experiment_is_the_close_call_one_behind_the_shield():
    root = Path(__file__).resolve().parents[1] / "experiments"
    shielded = load_experiment(root / "light_traffic_shield.yaml")
    plain = load_experiment(root / "light_traffic_ttc.yaml")
    assert shielded.env.pop("lane_change_shield") is True and shielded.tag == "tuned-fine-obs-ttc-shield"
    assert dataclasses.replace(shielded, tag=plain.tag) == plain


def test_replay_all_counts_what_the_shield_refused(tmp_path, capsys):
    trace = replay_all_dense(tmp_path, "random", "lane_change_shield: true")
    refused = int(trace["shielded"].sum())
    asked = int(trace["action"].isin(["LANE_LEFT", "LANE_RIGHT"]).sum())
    assert 0 < refused < asked
    assert not trace.loc[trace["shielded"], "action"].isin(["IDLE", "FASTER", "SLOWER"]).any()
    out = capsys.readouterr().out
    assert f"lane_change_shield refused {refused} of the {asked} lane changes asked for ({len(trace)} decisions)" in out


def test_merges_reads_the_lane_beyond_the_new_one():
    """A car two lanes over, alongside, may move into the new lane in the same step (MOBIL does not yield)."""
    for beyond_x, merges, safe in [(100.0, False, True), (100.0, True, False), (160.0, True, True)]:
        env = make_env("highway-v0", {**SCENE, "lane_change_shield": True, "lane_change_shield_merges": merges})
        env.reset(seed=0)
        me, other = env.core.controlled_vehicles
        place(me, 0, 100.0, 25.0)
        place(other, 2, beyond_x, 25.0)  # lane 1, the new lane, is empty
        assert lane_change_is_safe(env.core, me, "right", merges) is safe, (beyond_x, merges)
        _, _, _, _, infos = env.step({"agent_0": 2, "agent_1": IDLE})  # LANE_RIGHT
        assert infos["agent_0"]["shielded"] is not safe and me.target_lane_index[2] == (1 if safe else 0)
        env.close()
    env, me = scene(True, 100.0)  # a car alongside on the left; on the right lane 2, then the road's edge
    assert not lane_change_is_safe(env.core, me, "left", True) and lane_change_is_safe(env.core, me, "right", True)
    env.close()


def test_merges_is_validated_and_absent_when_off():
    on = validate_env_config("highway-v0", {"lane_change_shield": True})
    assert validate_env_config("highway-v0", {"lane_change_shield": True, "lane_change_shield_merges": False}) == on
    both = validate_env_config("highway-v0", {"lane_change_shield": True, "lane_change_shield_merges": True})
    assert both["lane_change_shield_merges"] is True and "lane_change_shield_merges" not in highway_config(both)
    with pytest.raises(ConfigError, match="lane_change_shield_merges must be true or false, got 'no'"):
        validate_env_config("highway-v0", {"lane_change_shield": True, "lane_change_shield_merges": "no"})
    with pytest.raises(ConfigError, match="lane_change_shield_merges needs lane_change_shield: true"):
        validate_env_config("highway-v0", {"lane_change_shield_merges": True})
