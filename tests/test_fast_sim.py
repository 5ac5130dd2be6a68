"""ind_sb3.envs.fast_sim: trajectories bit-identical to highway-env's simulation; only the patched env changes."""

from __future__ import annotations

import copy
import inspect
import math
import sys
from typing import Any

import gymnasium
import numpy as np
import pytest
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle

from ind_sb3.envs import fast_sim
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv, highway_config, make_env
from ind_sb3.envs.scenarios import validate_env_config

from .conftest import stock_single_agent_config

#: Persistent per-vehicle state the simulation writes (beyond the five named in the issue).
EXTRA_STATE = ("target_lane_index", "target_speed", "speed_index", "timer", "hit", "impact", "action")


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


def assert_same(a: Any, b: Any, where: str) -> None:
    """Bitwise equality: same type, same value, same sign of zero (NaN equals NaN)."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), f"{where}: {a!r} != {b!r}"
    elif isinstance(a, float | np.floating):
        same = (a != a and b != b) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
        assert same, f"{where}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def assert_same_traffic(core_a: Any, core_b: Any, where: str) -> None:
    """Every vehicle's position, speed, heading, crashed flag, lane index, lane object and extra state."""
    vehicles_a, vehicles_b = core_a.road.vehicles, core_b.road.vehicles
    assert [type(v) for v in vehicles_a] == [type(v) for v in vehicles_b], where
    lanes_a, lanes_b = core_a.road.network.lanes_list(), core_b.road.network.lanes_list()
    for i, (a, b) in enumerate(zip(vehicles_a, vehicles_b, strict=True)):
        at = f"{where} vehicle {i}"
        for name in ("position", "speed", "heading", "crashed", "lane_index"):
            assert_same(getattr(a, name), getattr(b, name), f"{at} {name}")
        assert np.array_equal(a.position, b.position) and a.speed == b.speed and a.heading == b.heading
        assert lanes_a.index(a.lane) == lanes_b.index(b.lane), f"{at} lane"
        for name in EXTRA_STATE:
            assert hasattr(a, name) == hasattr(b, name), f"{at} {name}"
            if hasattr(a, name):
                assert_same(getattr(a, name), getattr(b, name), f"{at} {name}")


def assert_same_rng(core_a: Any, core_b: Any) -> None:
    assert core_a.np_random.bit_generator.state == core_b.np_random.bit_generator.state
    assert core_a.road.np_random.bit_generator.state == core_b.road.np_random.bit_generator.state


def assert_fast_path_active(core: Any) -> None:
    """The road has the fast methods and nothing forces the stock fallback (classes, lanes, vehicles)."""
    fast = core.road.__dict__["step"].__self__
    assert isinstance(fast, fast_sim._FastRoad) and fast.road is core.road
    assert core.road.__dict__["act"].__self__ is fast
    assert fast._road_ok()
    assert all(fast._supported(v) for v in core.road.vehicles)
    assert all(fast._geometry(lane) is not None for lane in core.road.network.lanes_list())


def run_pair(
    fast: HighwayMultiAgentEnv,
    slow: HighwayMultiAgentEnv,
    seeds: list[int],
    episodes: int,
    max_steps: int,
    keep_going: bool = False,
    expect_fast: bool = True,
) -> dict[str, int]:
    """Drive both ind_sb3 envs with the same seeds and random actions; compare everything at every step.

    The first episode of a seed is reset with the seed, the next ones without (the env RNG continues). With
    ``keep_going`` the simulation continues (all agents idle) after the shared episode ended.
    Returns counts (crashed vehicles at episode ends, lane changes decided by traffic) to check coverage.
    """
    assert fast_sim.is_installed(fast.core) and not fast_sim.is_installed(slow.core)
    stats = {"crashed": 0, "lane_changes": 0, "steps": 0}
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for episode in range(episodes):
            reset_seed = seed if episode == 0 else None
            obs_f, info_f = fast.reset(seed=reset_seed)
            obs_s, info_s = slow.reset(seed=reset_seed)
            where = f"seed {seed} episode {episode}"
            assert_same(obs_f, obs_s, f"{where} reset obs")
            assert_same(info_f, info_s, f"{where} reset info")
            assert_same_traffic(fast.core, slow.core, f"{where} reset")
            if expect_fast:
                assert_fast_path_active(fast.core)
            for t in range(max_steps):
                if not fast.agents and not keep_going:
                    break
                targets = [getattr(v, "target_lane_index", None) for v in fast.core.road.vehicles]
                actions = {agent: int(rng.integers(0, 5)) for agent in fast.agents}
                result_f = fast.step(actions)
                result_s = slow.step(actions)
                # obs, rewards, terminations, truncations, infos
                assert_same(result_f, result_s, f"{where} step {t}")
                assert_same_traffic(fast.core, slow.core, f"{where} step {t}")
                assert fast.agents == slow.agents
                traffic = [v not in fast.core.controlled_vehicles for v in fast.core.road.vehicles]
                stats["lane_changes"] += sum(
                    other and before != v.target_lane_index
                    for v, before, other in zip(fast.core.road.vehicles, targets, traffic, strict=True)
                )
                stats["steps"] += 1
            stats["crashed"] += sum(v.crashed for v in fast.core.road.vehicles)
        assert_same_rng(fast.core, slow.core)
    return stats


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
