"""ind_sb3.envs.fast_sim: trajectories bit-identical to highway-env's simulation; only the patched env changes."""

from __future__ import annotations

import copy
import inspect
import sys
from typing import Any

import gymnasium
import numpy as np
import pytest
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.envs import fast_sim
from ind_sb3.envs.multi_agent import highway_config, make_env
from ind_sb3.envs.scenarios import validate_env_config

from .helpers import assert_same, assert_same_rng, assert_same_traffic, run_pair, stock_single_agent_config


def _class_snapshot() -> dict[type, dict[str, Any]]:
    """The attributes of every class defined in highway-env's modules.

    Without ``__slotnames__``: the cache that ``copyreg`` adds to a class the first time one of its instances is
    pickled or deep-copied (a parameter-sharing run pickles its env's vehicles), which is no change of behaviour.
    """
    classes = {
        obj
        for name, module in list(sys.modules.items())
        if name.startswith("highway_env")
        for obj in vars(module).values()
        if inspect.isclass(obj) and obj.__module__.startswith("highway_env")
    }
    return {cls: {k: v for k, v in vars(cls).items() if k != "__slotnames__"} for cls in classes}


#: Taken when pytest imports this module, before any test of the session installs anything.
CLASSES_AT_IMPORT = _class_snapshot()


def test_paper_setup_dense_traffic_is_bit_identical():
    """Density 5, 3 agents: many spawn crashes; a second episode per seed reset without a seed; the
    simulation goes on after the shared episode ended, while crashed cars are pushed apart."""
    fast, slow = make_env(), make_env(fast_simulation=False)
    stats = run_pair(fast, slow, seeds=[0, 1], episodes=2, max_steps=12, keep_going=True)
    assert stats["crashed"] >= 8 and stats["steps"] == 48


def test_light_traffic_is_bit_identical():
    """Density 1 and more cars: long episodes with lane changes (MOBIL) instead of crashes."""
    config = {"vehicles_density": 1, "vehicles_count": 14, "duration": 20}
    fast, slow = make_env(config=config), make_env(config=config, fast_simulation=False)
    stats = run_pair(fast, slow, seeds=[3], episodes=2, max_steps=20)
    assert stats["lane_changes"] > 0 and stats["steps"] >= 20


def test_highway_fast_v0_is_bit_identical():
    """5 Hz simulation, 3 lanes, no collision checks between uncontrolled cars."""
    fast = make_env("highway-fast-v0")
    slow = make_env("highway-fast-v0", fast_simulation=False)
    stats = run_pair(fast, slow, seeds=[0, 7], episodes=2, max_steps=15, keep_going=True)
    assert stats["crashed"] > 0


def test_other_traffic_classes_fall_back_to_stock():
    """AggressiveVehicle overrides IDM methods: the fast path must leave its decisions to the stock code."""
    config = {"other_vehicles_type": "highway_env.vehicle.behavior.AggressiveVehicle", "vehicles_count": 6}
    fast, slow = make_env(config=config), make_env(config=config, fast_simulation=False)
    run_pair(fast, slow, seeds=[2], episodes=1, max_steps=8, keep_going=True, expect_fast=False)


def test_one_agent_matches_stock_gymnasium_env():
    """ind_sb3 (fast observation, fast simulation) vs ``gymnasium.make("highway-v0")``, one agent."""
    full = validate_env_config("highway-v0", {"controlled_vehicles": 1})
    ours = make_env(config={"controlled_vehicles": 1})
    stock = gymnasium.make("highway-v0", config=stock_single_agent_config(full))
    core = stock.unwrapped
    for seed, episodes in ((4, 2), (5, 1)):
        rng = np.random.default_rng(seed)
        for episode in range(episodes):
            reset_seed = seed if episode == 0 else None
            obs, _ = ours.reset(seed=reset_seed)
            stock_obs, _ = stock.reset(seed=reset_seed)
            assert_same(obs["agent_0"], stock_obs, "reset obs")
            for t in range(15):
                action = int(rng.integers(0, 5))
                obs, rewards, terminations, truncations, _ = ours.step({"agent_0": action})
                stock_obs, reward, terminated, truncated, _ = stock.step(action)
                assert_same(obs["agent_0"], stock_obs, f"seed {seed} step {t} obs")
                assert rewards["agent_0"] == reward
                assert terminations["agent_0"] == terminated and truncations["agent_0"] == truncated
                assert_same_traffic(ours.core, core, f"seed {seed} step {t}")
                if terminated or truncated:
                    break
        assert_same_rng(ours.core, core)


def test_multi_agent_matches_stock_gymnasium_env_simulation():
    """The three-agent simulation against the stock multi-agent env, whatever vehicle 0 does."""
    full = validate_env_config("highway-v0", {})
    ours = make_env()
    stock = gymnasium.make("highway-v0", config=highway_config(full))
    rng = np.random.default_rng(11)
    ours.reset(seed=11)
    stock.reset(seed=11)
    for t in range(10):
        sampled = rng.integers(0, 5, size=3).tolist()
        # finished agents idle in ind_sb3's env; the stock env gets the same joint action
        joint = tuple(
            a if agent in ours.agents else ours._idle_action
            for a, agent in zip(sampled, ours.possible_agents, strict=True)
        )
        ours.step({agent: joint[i] for i, agent in enumerate(ours.possible_agents) if agent in ours.agents})
        stock.step(joint)
        assert_same_traffic(ours.core, stock.unwrapped, f"step {t}")


def test_install_patches_only_that_env():
    other = gymnasium.make("highway-v0").unwrapped
    patched = gymnasium.make("highway-v0").unwrapped
    fast_sim.install(patched)
    fast_sim.install(patched)  # idempotent
    hook = patched.__dict__["_reset"]
    fast_sim.install(patched)
    assert patched.__dict__["_reset"] is hook
    for env in (patched, other):
        env.reset(seed=0)
        env.step(env.action_space.sample())
    assert fast_sim.is_installed(patched) and not fast_sim.is_installed(other)
    assert isinstance(patched.road.__dict__["step"].__self__, fast_sim._FastRoad)
    assert patched.road.__dict__["step"].__self__.road is patched.road  # bound to the new road after reset
    assert "step" not in vars(other.road) and "act" not in vars(other.road) and "_reset" not in vars(other)
    assert type(other.road).step is Road.step
    after = _class_snapshot()
    assert len(CLASSES_AT_IMPORT) > 50
    for cls, before in CLASSES_AT_IMPORT.items():
        assert after[cls] == before, f"{cls.__name__} was modified"
    # A third env made after the install is stock too.
    third = gymnasium.make("highway-v0").unwrapped
    assert "step" not in vars(third.road) and not fast_sim.is_installed(third)


def test_globally_patched_class_falls_back_to_stock(monkeypatch):
    """If someone replaces a mirrored method on its class, the fast path must defer to it."""
    calls = []
    stock_acceleration = IDMVehicle.acceleration

    def counting(self, *args, **kwargs):
        calls.append(1)
        return stock_acceleration(self, *args, **kwargs)

    env = make_env(config={"vehicles_count": 6})
    env.reset(seed=0)
    monkeypatch.setattr(IDMVehicle, "acceleration", counting)
    env.step({agent: 1 for agent in env.agents})
    assert calls


def test_deep_copy_drives_its_own_road():
    """highway-env supports deepcopy of an env; the copy's fast methods must act on the copied road."""
    fast, slow = make_env(), make_env(fast_simulation=False)
    fast.reset(seed=3)
    slow.reset(seed=3)
    copied = copy.deepcopy(fast.core)
    assert copied.road.__dict__["step"].__self__.road is copied.road
    for t in range(4):
        joint = (t % 5, 1, 3)
        for core in (copied, slow.core):
            core.time += 1 / core.config["policy_frequency"]
            core._simulate(joint)
        assert_same_traffic(copied, slow.core, f"step {t}")
    # the original was not advanced by the copy's steps
    assert not np.array_equal(fast.core.road.vehicles[0].position, slow.core.road.vehicles[0].position)


def test_changed_highway_env_code_disables_the_fast_path(monkeypatch):
    """A mirrored function whose source differs from the reproduced release: warn, stay stock."""
    monkeypatch.setattr(fast_sim, "_stock_state", {})
    monkeypatch.setitem(fast_sim._STOCK_DIGESTS, "IDMVehicle.mobil", "0" * 16)
    core = gymnasium.make("highway-v0").unwrapped
    with pytest.warns(RuntimeWarning, match="IDMVehicle.mobil differs"):
        fast_sim.install(core)
    assert not fast_sim.is_installed(core) and "step" not in vars(core.road)


def random_scene(rng: np.random.Generator) -> Road:
    """A crowded 4-lane stretch: IDM cars mid lane change, controlled cars, crashed cars, an obstacle."""
    from highway_env.road.road import RoadNetwork
    from highway_env.vehicle.controller import MDPVehicle
    from highway_env.vehicle.objects import Obstacle

    network = RoadNetwork.straight_road_network(4, speed_limit=30)
    road = Road(network=network, np_random=np.random.default_rng(0))
    for k in range(16):
        lane = int(rng.integers(0, 4))
        position = [rng.uniform(0, 120), 4.0 * lane + rng.normal(0, 0.8)]
        heading = rng.normal(0, 0.08)
        speed = rng.uniform(0, 32)
        if k < 3:
            vehicle = MDPVehicle(road, position, heading, speed)
            vehicle.act(["LANE_LEFT", "IDLE", "FASTER", "LANE_RIGHT", "SLOWER"][int(rng.integers(0, 5))])
        else:
            vehicle = IDMVehicle(road, position, heading, speed, timer=rng.uniform(0, 2))
            vehicle.randomize_behavior()
            side = vehicle.lane_index[2] + int(rng.choice([-1, 0, 1]))
            vehicle.target_lane_index = (*vehicle.lane_index[:2], min(max(side, 0), 3))
        vehicle.crashed = bool(rng.random() < 0.1)
        road.vehicles.append(vehicle)
    road.objects.append(Obstacle(road, [rng.uniform(20, 100), 4.0 * int(rng.integers(0, 4))]))
    return road


@pytest.mark.parametrize("seed", range(4))
def test_random_scenes_are_bit_identical(seed):
    """Rare decisions in crowded scenes: aborted lane changes, MOBIL near thresholds, obstacles, pile-ups."""
    rng = np.random.default_rng(seed)
    for _ in range(12):
        stock = random_scene(rng)
        fast = copy.deepcopy(stock)
        fast_sim._install_road(fast)
        assert "step" in vars(fast) and "step" not in vars(stock)
        for frame in range(6):
            for road in (stock, fast):
                road.act()
                road.step(1 / 15)
            holder_a, holder_b = type("Env", (), {"road": stock})(), type("Env", (), {"road": fast})()
            assert_same_traffic(holder_a, holder_b, f"seed {seed} frame {frame}")
            for a, b in zip(stock.objects, fast.objects, strict=True):
                assert_same(a.crashed, b.crashed, "obstacle crashed")
                assert_same(a.hit, b.hit, "obstacle hit")


@pytest.mark.parametrize("seed", range(3))
def test_collision_replica_matches_are_polygons_intersecting(seed):
    """The separating-axis replica against highway-env's function near contact, translation bit for bit."""
    from highway_env import utils
    from highway_env.road.road import RoadNetwork
    from highway_env.vehicle.kinematics import Vehicle

    if not fast_sim._verify_stock()["exact_dot"]:
        pytest.skip("NumPy's dot product rounds differently here: the stock function is used instead")
    road = Road(network=RoadNetwork.straight_road_network(4))
    rng = np.random.default_rng(seed)
    outcomes = set()
    for _ in range(300):
        a = Vehicle(road, [rng.uniform(0, 500), rng.uniform(-2, 14)], heading=rng.normal(0, 0.3), speed=25.0)
        offset = rng.normal(0, 3, size=2) * [2.0, 1.0]
        b = Vehicle(road, a.position + offset, heading=rng.normal(0, 0.3), speed=rng.uniform(0, 30))
        dt = 1 / 15
        expected = utils.are_polygons_intersecting(a.polygon(), b.polygon(), a.velocity * dt, b.velocity * dt)
        dv = (a.velocity * dt - b.velocity * dt).tolist()
        actual = fast_sim._polygons_intersecting(a.polygon().tolist(), b.polygon().tolist(), *dv)
        assert actual is not None
        assert actual[:2] == expected[:2]
        if expected[1]:
            assert actual[2].tobytes() == expected[2].tobytes()
        else:
            assert actual[2] is None and expected[2] is None
        outcomes.add(expected[:2])
    assert {(True, True), (False, True), (False, False)} <= outcomes
