"""``headway_shield``: an action that keeps an agent too near the car ahead is driven as SLOWER."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ind_sb3.config import ConfigError
from ind_sb3.envs.multi_agent import highway_config, make_env
from ind_sb3.envs.rules import SAFE_LANE_CHANGE_GAP, headway_is_safe, speed_heading_for
from ind_sb3.envs.scenarios import validate_env_config
from ind_sb3.experiment import load_experiment

from .helpers import FASTER, IDLE, SLOWER, place, replay_all_dense

LANE_LEFT = 0
SCENE = {"controlled_vehicles": 2, "vehicles_count": 0, "lanes_count": 3}
TTC = 3.0
LENGTH = 5.0  # highway-env's vehicle length: gaps are bumper to bumper


def scene(front_x: float, front_speed: float, headway: float = TTC, front_lane: int = 1, **extra):
    """agent_0 in lane 1 at x=100, 25 m/s; agent_1 in ``front_lane`` at ``front_x``."""
    env = make_env("highway-v0", {**SCENE, "headway_shield": headway, **extra})
    env.reset(seed=0)
    me, other = env.core.controlled_vehicles
    place(me, 1, 100.0, 25.0)
    place(other, front_lane, front_x, front_speed)
    return env, me


def test_the_rule_brakes_for_close_or_closing_cars_ahead_only():
    for front_x, front_speed, safe in [
        (100.0 + LENGTH + SAFE_LANE_CHANGE_GAP - 0.5, 25.0, False),  # too close, same speed
        (100.0 + LENGTH + SAFE_LANE_CHANGE_GAP + 0.5, 25.0, True),
        (100.0 + LENGTH + 30.0, 25.0 - 30.0 / TTC - 1.0, False),  # 30 m ahead, met within TTC
        (100.0 + LENGTH + 30.0, 25.0 - 30.0 / TTC + 1.0, True),
        (100.0 - LENGTH - 2.0, 40.0, True),  # behind: not the shield's business
    ]:
        env, me = scene(front_x, front_speed)
        assert headway_is_safe(env.core, me, TTC) is safe, (front_x, front_speed)
        assert headway_is_safe(env.core, me, TTC, "left")  # the lane it would move to is empty
        env.close()
    env, me = scene(100.0 + LENGTH + 30.0, 25.0 - 30.0 / TTC - 1.0, front_lane=0)  # the closing car is on the left
    assert headway_is_safe(env.core, me, TTC) and not headway_is_safe(env.core, me, TTC, "left")
    assert headway_is_safe(env.core, me, TTC, "right")
    env.close()


@pytest.mark.parametrize("action", [FASTER, IDLE])
def test_too_near_the_car_ahead_keeping_the_lane_is_driven_as_slower(action):
    env, me = scene(100.0 + LENGTH + 20.0, 15.0)  # 20 m ahead, 10 m/s slower: met in 2 s
    _, _, _, _, infos = env.step({"agent_0": action, "agent_1": IDLE})
    assert infos["agent_0"]["braked"] and not infos["agent_1"]["braked"]
    assert me.target_speed < 25.0 and me.target_lane_index[2] == 1
    env.close()
    # Where the new lane is clear, a lane change is the escape and goes through.
    env, me = scene(100.0 + LENGTH + 20.0, 15.0)
    _, _, _, _, infos = env.step({"agent_0": LANE_LEFT, "agent_1": IDLE})
    assert not infos["agent_0"]["braked"] and me.target_lane_index[2] == 0
    env.close()


def test_a_lane_change_towards_a_closing_car_is_driven_as_slower():
    env, me = scene(100.0 + LENGTH + 20.0, 15.0, front_lane=0)  # the closing car is in the left lane
    _, _, _, _, infos = env.step({"agent_0": LANE_LEFT, "agent_1": IDLE})
    assert infos["agent_0"]["braked"] and me.target_lane_index[2] == 1 and me.target_speed < 25.0
    env.close()
    env, me = scene(100.0 + LENGTH + 20.0, 15.0, front_lane=0)
    _, _, _, _, infos = env.step({"agent_0": IDLE, "agent_1": IDLE})  # its own lane is clear
    assert not infos["agent_0"]["braked"] and me.target_speed == 25.0
    env.close()


def test_slower_and_safe_actions_pass_and_off_means_absent():
    env, me = scene(100.0 + LENGTH + 20.0, 15.0)
    _, _, _, _, infos = env.step({"agent_0": SLOWER, "agent_1": IDLE})
    assert not infos["agent_0"]["braked"]  # it already brakes
    env.close()
    env, me = scene(100.0 + LENGTH + 80.0, 25.0)
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert not infos["agent_0"]["braked"] and me.target_speed > 25.0
    env.close()
    env, me = scene(100.0 + LENGTH + 20.0, 15.0, headway=0)
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert "braked" not in infos["agent_0"] and me.target_speed > 25.0  # highway-env's own driving
    env.close()


def test_anticipate_reads_the_closing_speed_at_the_speed_faster_heads_for():
    # 40 m ahead at 15 m/s: met in 4 s at 25 m/s (let through with T = 3), in 2.7 s at FASTER's 30 m/s.
    front = (100.0 + LENGTH + 40.0, 15.0)
    env, me = scene(*front)
    assert speed_heading_for(me, faster=True) == 30.0 and speed_heading_for(me, faster=False) == 25.0
    assert headway_is_safe(env.core, me, TTC) and not headway_is_safe(env.core, me, TTC, speed=30.0)
    assert headway_is_safe(env.core, me, TTC, speed=20.0)  # a lower speed does not relax the rule ...
    env.close()
    env, me = scene(100.0 + LENGTH + 28.0, 15.0)  # ... met in 2.8 s now: braked whatever the action heads for
    assert not headway_is_safe(env.core, me, TTC, speed=20.0)
    env.close()
    for anticipate, braked in [(False, False), (True, True)]:
        env, me = scene(*front, headway_shield_anticipate=anticipate)
        _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
        assert infos["agent_0"]["braked"] is braked and bool(me.target_speed < 25.0) is braked
        env.close()
    env, me = scene(*front, headway_shield_anticipate=True)
    _, _, _, _, infos = env.step({"agent_0": IDLE, "agent_1": IDLE})  # IDLE keeps 25 m/s: 4 s, let through
    assert not infos["agent_0"]["braked"] and me.target_speed == 25.0
    env.close()
    env, me = scene(100.0 + LENGTH + 80.0, 25.0, headway_shield_anticipate=True)
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})  # 80 m at 5 m/s closing: 16 s
    assert not infos["agent_0"]["braked"] and me.target_speed == 30.0
    env.close()


def test_the_key_is_validated_and_left_out_until_given():
    full = validate_env_config("highway-v0", {})
    assert "headway_shield" not in full and validate_env_config("highway-v0", {"headway_shield": 0}) == full
    on = validate_env_config("highway-v0", {"headway_shield": 3})
    assert on["headway_shield"] == 3 and "headway_shield" not in highway_config(on)
    for bad in ("yes", True, -1.0, float("nan")):
        with pytest.raises(ConfigError, match=r"headway_shield must be a time to collision in seconds >= 0"):
            validate_env_config("highway-v0", {"headway_shield": bad})
    with pytest.raises(ConfigError, match=r"headway_shield needs action\.type 'DiscreteMetaAction'"):
        validate_env_config("racetrack-v0", {"headway_shield": 3})
    with pytest.raises(ConfigError, match="with longitudinal: false"):
        validate_env_config(
            "highway-v0", {"headway_shield": 3, "action": {"type": "DiscreteMetaAction", "longitudinal": False}}
        )
    assert validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_anticipate": False}) == on
    both = validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_anticipate": True})
    assert both["headway_shield_anticipate"] is True and "headway_shield_anticipate" not in highway_config(both)
    with pytest.raises(ConfigError, match="headway_shield_anticipate must be true or false, got 'yes'"):
        validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_anticipate": "yes"})
    with pytest.raises(ConfigError, match=r"headway_shield_anticipate needs headway_shield \(a time"):
        validate_env_config("highway-v0", {"headway_shield_anticipate": True})


def test_replay_all_counts_the_braked_decisions(tmp_path, capsys):
    trace = replay_all_dense(tmp_path, "idle", "headway_shield: 3")
    braked = int(trace["braked"].sum())
    assert 0 < braked < len(trace) and (trace.loc[trace["braked"], "action"] == "IDLE").all()
    assert f"headway_shield drove {braked} of the {len(trace)} decisions as SLOWER" in capsys.readouterr().out


def test_the_committed_shields_experiment_is_the_lane_change_shield_one_with_the_headway_shield():
    root = Path(__file__).resolve().parents[1] / "experiments"
    both = load_experiment(root / "light_traffic_shields.yaml")
    one = load_experiment(root / "light_traffic_shield.yaml")
    assert both.env.pop("headway_shield") == 3.0 and both.tag == "tuned-fine-obs-ttc-shields"
    assert dataclasses.replace(both, tag=one.tag) == one


def test_the_committed_paper_shields_experiment_is_the_close_call_one_behind_both_shields():
    root = Path(__file__).resolve().parents[1] / "experiments"
    both = load_experiment(root / "paper_shields.yaml")
    plain = load_experiment(root / "paper_ttc.yaml")
    assert (both.env.pop("lane_change_shield"), both.env.pop("headway_shield")) == (True, 3.0)
    assert both.tag == "tuned-ttc-shields" and dataclasses.replace(both, tag=plain.tag) == plain


def test_the_shields_stand_aside_for_vehicles_that_drive_themselves():
    env, _ = scene(100.0 + LENGTH + 20.0, 15.0, lane_change_shield=True)  # agent_0 would be braked
    env.replace_controlled_vehicles()  # IDM/MOBIL, as the idm baseline does: it ignores the actions
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert not infos["agent_0"]["braked"] and not infos["agent_0"]["shielded"]
    env.reset(seed=0)  # a reset brings back the meta-action vehicles, and the shields with them
    me, other = env.core.controlled_vehicles
    place(me, 1, 100.0, 25.0)
    place(other, 1, 100.0 + LENGTH + 20.0, 15.0)
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert infos["agent_0"]["braked"]
    env.close()


def test_the_shields_stand_aside_only_for_the_vehicles_that_drive_themselves():
    # Mixed autonomy (evaluate --partners idm): agent_1 becomes IDM/MOBIL, agent_0 keeps its driver and the rules.
    env, me = scene(100.0 + LENGTH + 20.0, 15.0, lane_change_shield=True, headway_shield_stop=True)
    env.replace_controlled_vehicles(agents=["agent_1"])
    kinds = [type(v).__name__ for v in env.core.controlled_vehicles]
    assert kinds[0] != "IDMVehicle" and kinds[1] == "IDMVehicle" and env.core.controlled_vehicles[0] is me
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": FASTER})
    assert infos["agent_0"]["braked"] and not infos["agent_1"]["braked"] and not infos["agent_1"]["stopped"]
    with pytest.raises(ValueError, match="unknown agents"):
        env.replace_controlled_vehicles(agents=["agent_7"])
    env.close()


def test_the_committed_paper_ippo_shields_experiment_is_the_shielded_one_with_ppo_defaults():
    root = Path(__file__).resolve().parents[1] / "experiments"
    ppo = load_experiment(root / "paper_ppo_shields.yaml")
    dqn = load_experiment(root / "paper_shields.yaml")
    assert ppo.algo == ["ppo"] * 3 and ppo.tag == "ttc-shields" and not ppo.hyperparams
    assert dataclasses.replace(ppo, algo=dqn.algo, tag=dqn.tag, hyperparams=dqn.hyperparams) == dqn


def test_stop_brakes_below_the_lowest_target_speed_behind_a_standing_car_only():
    wreck = (100.0 + LENGTH + 25.0, 0.0)  # standing 25 m ahead
    speeds = {}
    for stop in (False, True):
        env, me = scene(*wreck, headway_shield_stop=stop)
        _, _, _, _, infos = env.step({"agent_0": IDLE, "agent_1": IDLE})
        assert infos["agent_0"]["braked"] and infos["agent_0"].get("stopped", False) is stop
        # SLOWER's lowest target is 20 m/s; with the key the target is the standing car's speed.
        assert me.target_speed == (0.0 if stop else 20.0) and not me.crashed
        speeds[stop] = me.speed
        env.close()
    assert speeds[True] < speeds[False] - 5.0  # it brakes harder than SLOWER can
    # The policy's own SLOWER is braked likewise; a car ahead at SLOWER's speed or faster is left to SLOWER.
    env, me = scene(*wreck, headway_shield_stop=True)
    _, _, _, _, infos = env.step({"agent_0": SLOWER, "agent_1": IDLE})
    assert infos["agent_0"]["stopped"] and me.target_speed == 0.0
    env.close()
    env, me = scene(100.0 + LENGTH + 25.0, 20.0, headway_shield_stop=True)  # 5 m/s slower, 25 m: met in 5 s
    _, _, _, _, infos = env.step({"agent_0": SLOWER, "agent_1": IDLE})
    assert not infos["agent_0"]["stopped"] and me.target_speed == 20.0
    env.close()
    env, me = scene(100.0 + LENGTH + 25.0, 10.0, headway_shield_stop=True)  # 15 m/s slower: too near
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert infos["agent_0"]["braked"] and infos["agent_0"]["stopped"] and me.target_speed == 10.0
    # The next decision sets the target again: FASTER from the speed reached, when the way is clear.
    place(env.core.controlled_vehicles[1], 0, 100.0, 10.0)  # the slow car moves away to the left lane
    _, _, _, _, infos = env.step({"agent_0": FASTER, "agent_1": IDLE})
    assert not infos["agent_0"]["braked"] and not infos["agent_0"]["stopped"] and me.target_speed > 10.0
    env.close()


def test_stop_is_validated_and_absent_when_off():
    assert "headway_shield_stop" not in validate_env_config("highway-v0", {"headway_shield": 3})
    on = validate_env_config("highway-v0", {"headway_shield": 3})
    assert validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_stop": False}) == on
    both = validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_stop": True})
    assert both["headway_shield_stop"] is True and "headway_shield_stop" not in highway_config(both)
    with pytest.raises(ConfigError, match="headway_shield_stop must be true or false, got 1"):
        validate_env_config("highway-v0", {"headway_shield": 3, "headway_shield_stop": 1})
    with pytest.raises(ConfigError, match="headway_shield_stop needs headway_shield"):
        validate_env_config("highway-v0", {"headway_shield_stop": True})


@pytest.mark.parametrize(
    ("name", "base", "key", "tag"),
    [
        (
            "light_traffic_shields_anticipate",
            "light_traffic_shields",
            "headway_shield_anticipate",
            "tuned-fine-obs-ttc-shields-anticipate",
        ),
        ("paper_shields_anticipate", "paper_shields", "headway_shield_anticipate", "tuned-ttc-shields-anticipate"),
        ("paper_shields_stop", "paper_shields_anticipate", "headway_shield_stop", "tuned-ttc-shields-stop"),
        (
            "light_traffic_shields_merges",
            "light_traffic_shields_anticipate",
            "lane_change_shield_merges",
            "tuned-fine-obs-ttc-shields-merges",
        ),
    ],
)
def test_a_committed_shield_experiment_is_its_base_with_one_key_more(name, base, key, tag):
    root = Path(__file__).resolve().parents[1] / "experiments"
    exp, base_exp = load_experiment(root / f"{name}.yaml"), load_experiment(root / f"{base}.yaml")
    assert exp.env.pop(key) is True and key not in base_exp.env
    assert exp.tag == tag and dataclasses.replace(exp, tag=base_exp.tag) == base_exp


def test_replay_all_counts_the_decisions_braked_to_the_car_ahead(tmp_path, capsys):
    trace = replay_all_dense(tmp_path, "idle", "headway_shield: 3\n  headway_shield_stop: true")
    stopped = trace[trace["stopped"]]
    assert 0 < len(stopped) <= int(trace["braked"].sum()) and stopped["braked"].all()  # IDLE, braked to stop
    # A row's state is the one before its decision: the agent's next row shows the target below SLOWER's 20 m/s.
    after = trace.sort_values("step").groupby(["episode", "agent"])["target_speed"].shift(-1)[stopped.index]
    assert after.notna().any() and (after.dropna() < 20.0).all()
    out = capsys.readouterr().out
    assert f"headway_shield_stop braked {len(stopped)} SLOWER decisions to the slower car ahead's speed" in out
