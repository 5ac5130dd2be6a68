"""``KinematicsObserver`` must reproduce highway-env's ``KinematicObservation`` bit for bit.

Traffic states are simulated once per module and deep-copied, so that many option combinations can be
compared on the same states; the stock observation (pandas) dominates the run time.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np
import pytest
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.observation import KinematicObservation
from highway_env.road.lane import StraightLane
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, Obstacle

from ind_sb3.envs.observation import KinematicsObserver

PAPER_FEATURES = ["presence", "x", "y", "vx", "vy", "cos_h"]
ALL_FEATURES = [
    "presence",
    "x",
    "y",
    "vx",
    "vy",
    "heading",
    "cos_h",
    "sin_h",
    "cos_d",
    "sin_d",
    "long_off",
    "lat_off",
    "ang_off",
]
FEATURE_SETS = [
    PAPER_FEATURES,
    ALL_FEATURES,
    ["sin_h", "x", "presence", "heading", "vx"],  # subset in another order
    ["cos_d", "sin_d", "long_off", "lat_off", "ang_off", "y"],
]
# Covers normalising features that the default range does not touch, int bounds and NaN entries (heading
# of obstacles).
CUSTOM_RANGE = {"x": [-60, 60], "vy": [-3.0, 3.0], "heading": [-0.5, 0.5], "presence": [0, 2]}
OPTION_VALUES: dict[str, list[Any]] = {
    "features": FEATURE_SETS,
    "normalize": [True, False],
    "absolute": [False, True],
    "order": ["sorted", "shuffled"],
    "clip": [True, False],
    "see_behind": [False, True],
    "vehicles_count": [5, 1, 15],
    "include_obstacles": [True, False],
    "features_range": [None, CUSTOM_RANGE],
    "observe_intentions": [False, True],
}
DEFAULT_OPTIONS = {name: values[0] for name, values in OPTION_VALUES.items()}


def _option_combinations() -> list[dict[str, Any]]:
    """Default options, every single-option variation, and seeded random combinations."""
    combos = [dict(DEFAULT_OPTIONS)]
    for name, values in OPTION_VALUES.items():
        for value in values[1:]:
            combos.append({**DEFAULT_OPTIONS, name: value})
    rng = np.random.default_rng(1234)
    for _ in range(22):
        combos.append({name: values[rng.integers(len(values))] for name, values in OPTION_VALUES.items()})
    return combos


COMBOS = _option_combinations()


def _combo_id(combo: dict[str, Any]) -> str:
    """Short readable id of an option combination."""
    parts = [f"f{FEATURE_SETS.index(combo['features'])}"]
    parts += [f"{name[:6]}={value}" for name, value in combo.items() if name not in ("features", "features_range")]
    parts.append("customrange" if combo["features_range"] else "lazyrange")
    return ",".join(parts)


def _config(combo: dict[str, Any]) -> dict[str, Any]:
    """Per-agent Kinematics observation config, fresh (the stock code may keep references to it)."""
    return {"type": "Kinematics", **copy.deepcopy(combo)}


def _paper_config(**overrides: Any) -> dict[str, Any]:
    """highway-v0 config of the paper setup (3 controlled vehicles, 10 others, density 5)."""
    config: dict[str, Any] = {
        "controlled_vehicles": 3,
        "vehicles_count": 10,
        "vehicles_density": 5,
        "observation": {
            "type": "MultiAgentObservation",
            "observation_config": {"type": "Kinematics", "features": PAPER_FEATURES},
        },
        "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
    }
    config.update(overrides)
    return config


def _random_actions(env: AbstractEnv, rng: np.random.Generator) -> Any:
    """Random meta-actions for all controlled vehicles, drawn from the given generator."""
    n = len(env.controlled_vehicles)
    actions = tuple(int(a) for a in rng.integers(0, 5, size=n))
    return actions if env.config["action"]["type"] == "MultiAgentAction" else actions[0]


def _snapshots(env_id: str, config: dict[str, Any], seed: int, steps: int) -> Iterator[AbstractEnv]:
    """Deep copies of an environment along a random-action trajectory (resetting when done)."""
    env = gym.make(env_id, config=config)
    env.reset(seed=seed)
    unwrapped: AbstractEnv = env.unwrapped  # type: ignore[assignment]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(_random_actions(unwrapped, rng))
        yield copy.deepcopy(unwrapped)
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 30)))
    env.close()


def _add_obstacles(env: AbstractEnv) -> None:
    """Put obstacles and a landmark around the first controlled vehicle, some seen and some not."""
    ego = env.controlled_vehicles[0]
    road = env.road
    for offset, heading in [
        ((25.0, 0.0), 0.3),
        ((-4.0, 4.0), 0.0),
        ((-30.0, 0.0), 1.0),
        ((150.0, 4.0), -2.0),
    ]:
        road.objects.append(Obstacle(road, ego.position + np.array(offset), heading=heading))
    road.objects.append(Landmark(road, ego.position + np.array([60.0, -4.0]), heading=0.1))


@pytest.fixture(scope="module")
def traffic_states() -> list[AbstractEnv]:
    """Random highway-v0 traffic states: multi-agent paper setup and single agent, some with obstacles."""
    states = list(_snapshots("highway-v0", _paper_config(), seed=3, steps=8))
    single = {
        "vehicles_count": 15,
        "lanes_count": 3,
        "observation": {"type": "Kinematics"},
        "action": {"type": "DiscreteMetaAction"},
    }
    states += list(_snapshots("highway-v0", single, seed=5, steps=5))
    for state in states[::2]:
        _add_obstacles(state)
    return states


def assert_same_observations(
    env: AbstractEnv, config: dict[str, Any], vehicles: list[Vehicle], expect_error: bool = False
) -> None:
    """Stock and vectorised observations of ``vehicles`` are bit-identical and consume the RNG identically.

    Both are evaluated on the same state: the env RNG state is saved before the stock observations and
    restored before ours. With ``expect_error``, the stock code must raise and ours must raise the same.
    """
    rng_state = copy.deepcopy(env.np_random.bit_generator.state)
    expected: list[np.ndarray] = []
    if expect_error:
        stock = KinematicObservation(env, **_config_copy(config))
        stock.observer_vehicle = vehicles[0]
        with pytest.raises(Exception) as stock_error:
            stock.observe()
        with pytest.raises(stock_error.type):
            KinematicsObserver(env, _config_copy(config)).observe(vehicles)
        return
    for vehicle in vehicles:
        stock = KinematicObservation(env, **_config_copy(config))
        stock.observer_vehicle = vehicle
        expected.append(stock.observe())
    rng_after_stock = copy.deepcopy(env.np_random.bit_generator.state)
    env.np_random.bit_generator.state = rng_state

    actual = KinematicsObserver(env, _config_copy(config)).observe(vehicles)
    assert env.np_random.bit_generator.state == rng_after_stock
    assert len(actual) == len(expected)
    for exp, act in zip(expected, actual, strict=True):
        assert act.dtype == exp.dtype
        assert act.shape == exp.shape
        assert np.array_equal(act, exp, equal_nan=True)
        assert act.tobytes() == exp.tobytes()  # also -0.0 vs 0.0 and NaN payloads


def _config_copy(config: dict[str, Any]) -> dict[str, Any]:
    """Deep copy, so that neither implementation can see the other's mutations."""
    return copy.deepcopy(config)


@pytest.mark.parametrize("combo", COMBOS, ids=_combo_id)
def test_random_traffic_states(traffic_states: list[AbstractEnv], combo: dict[str, Any]) -> None:
    """Every option combination matches stock for every controlled vehicle of every state."""
    for state in traffic_states:
        assert_same_observations(state, _config(combo), list(state.controlled_vehicles))


@pytest.fixture(scope="module")
def curved_states() -> list[AbstractEnv]:
    """States with sine and circular lanes (merge-v0 also has an obstacle)."""
    states = list(_snapshots("roundabout-v0", {}, seed=2, steps=6))
    states += list(_snapshots("merge-v0", {}, seed=4, steps=3))
    return states


@pytest.mark.parametrize("combo", COMBOS[::4], ids=_combo_id)
def test_curved_lanes_and_road_obstacles(curved_states: list[AbstractEnv], combo: dict[str, Any]) -> None:
    """Non-straight observer lanes use the exact scalar keys; results still match stock."""
    lane_types = {type(v.lane) for s in curved_states for v in s.controlled_vehicles}
    assert lane_types - {StraightLane}, "no observer on a curved lane"
    assert any(s.road.objects for s in curved_states)
    for state in curved_states:
        assert_same_observations(state, _config(combo), list(state.controlled_vehicles))


def _crash_state(traffic_states: list[AbstractEnv]) -> AbstractEnv:
    """A paper-setup state with a pile-up: several vehicles at exactly the same position, crashed."""
    state = copy.deepcopy(traffic_states[1])
    ego = state.controlled_vehicles[0]
    others = [v for v in state.road.vehicles if v is not ego]
    near = sorted(others, key=lambda v: np.linalg.norm(v.position - ego.position))[:3]
    # Two others exactly stacked in front of the ego (exact tie of the sort keys), one touching the ego.
    near[0].position = ego.position + np.array([12.0, 0.0])
    near[1].position = near[0].position.copy()
    near[2].position = ego.position + np.array([3.0, 0.5])
    for _ in range(2):  # let the collisions register and the crashed vehicles brake
        state.road.act()
        state.road.step(1 / state.config["simulation_frequency"])
    return state


@pytest.mark.parametrize("combo", COMBOS[::3], ids=_combo_id)
def test_crashed_vehicles(traffic_states: list[AbstractEnv], combo: dict[str, Any]) -> None:
    """Crashed and overlapping vehicles, including exact ties of the sort key."""
    state = _crash_state(traffic_states)
    assert sum(v.crashed for v in state.road.vehicles) >= 2
    assert_same_observations(state, _config(combo), list(state.controlled_vehicles))


def _boundary_state(traffic_states: list[AbstractEnv]) -> tuple[AbstractEnv, list[Vehicle]]:
    """Vehicles exactly at, just inside and just outside the perception distance and the see-behind limit."""
    state = copy.deepcopy(traffic_states[3])
    ego = state.controlled_vehicles[0]
    distance = state.PERCEPTION_DISTANCE
    others = [v for v in state.road.vehicles if v not in state.controlled_vehicles]
    behind = -2 * ego.LENGTH
    lane = ego.lane
    ego_long, ego_lat = lane.local_coordinates(ego.position)
    placed = [
        ego.position + np.array([distance, 0.0]),  # exactly at the limit: not perceived
        ego.position + np.array([-np.nextafter(distance, 0.0), 0.0]),  # just inside
        ego.position + np.array([np.nextafter(distance, np.inf), 4.0]),  # just outside
        ego.position + distance * np.array([np.cos(0.3), np.sin(0.3)]),  # at the limit up to rounding
        ego.position + distance * np.array([np.cos(2.9), np.sin(2.9)]),
        lane.position(ego_long + behind, ego_lat + 4.0),  # at the see-behind limit
        lane.position(ego_long + np.nextafter(behind, 0.0), ego_lat - 4.0),
        lane.position(ego_long + 40.0, ego_lat + 4.0),  # exact tie with the next one, other lane
        lane.position(ego_long + 40.0, ego_lat - 4.0),
    ]
    for vehicle, position in zip(others, placed, strict=False):
        vehicle.position = np.asarray(position, dtype=np.float64)
    state.road.objects.append(Obstacle(state.road, lane.position(ego_long + behind, ego_lat)))
    state.road.objects.append(Obstacle(state.road, ego.position + distance * np.array([np.cos(0.2), -np.sin(0.2)])))
    return state, others[: len(placed)]


@pytest.mark.parametrize("see_behind", [False, True])
@pytest.mark.parametrize("order", ["sorted", "shuffled"])
@pytest.mark.parametrize("features", [PAPER_FEATURES, ALL_FEATURES])
def test_perception_and_see_behind_limits(
    traffic_states: list[AbstractEnv], see_behind: bool, order: str, features: list[str]
) -> None:
    """Objects on the decision boundaries of ``Road.close_objects_to`` are treated like stock."""
    state, placed = _boundary_state(traffic_states)
    ego = state.controlled_vehicles[0]
    distance = state.PERCEPTION_DISTANCE
    assert np.linalg.norm(placed[0].position - ego.position) == distance
    assert np.linalg.norm(placed[1].position - ego.position) < distance
    config = {
        "type": "Kinematics",
        "features": features,
        "vehicles_count": 15,
        "see_behind": see_behind,
        "order": order,
        "absolute": True,
        "normalize": False,
    }
    assert_same_observations(state, config, list(state.controlled_vehicles))
    ours = KinematicsObserver(state, config).observe([ego])[0]
    rows = {tuple(row[1:3]) for row in ours[ours[:, 0] == 1]}
    assert tuple(placed[0].position.astype(np.float32)) not in rows  # exactly at the perception distance
    # Just inside the perception distance, but behind: perceived only with see_behind.
    assert (tuple(placed[1].position.astype(np.float32)) in rows) == see_behind


def test_vehicles_count_one_returns_all_perceived(traffic_states: list[AbstractEnv]) -> None:
    """Stock ``count=0`` disables truncation, so the observation is taller than the space: kept as is."""
    state = traffic_states[0]
    config = {"type": "Kinematics", "vehicles_count": 1}
    ours = KinematicsObserver(state, config)
    obs = ours.observe(state.controlled_vehicles)
    assert ours.space().shape == (1, 5)
    assert max(o.shape[0] for o in obs) > 1
    assert_same_observations(state, config, list(state.controlled_vehicles))


class _OffsetVehicle(Vehicle):
    """A vehicle class with its own ``to_dict``, which only the stock code knows how to use."""

    def to_dict(self, origin_vehicle: Vehicle | None = None, observe_intentions: bool = True) -> dict:
        d = super().to_dict(origin_vehicle, observe_intentions)
        d["x"] += 0.125
        return d


def test_fallback_for_custom_to_dict_and_unknown_features(traffic_states: list[AbstractEnv]) -> None:
    """Unsupported vehicle classes and unknown features go through the stock code path."""
    state = copy.deepcopy(traffic_states[0])
    ego = state.controlled_vehicles[0]
    other = _OffsetVehicle(state.road, ego.position + np.array([15.0, 0.0]), heading=0.0, speed=20.0)
    state.road.vehicles.append(other)
    config = {"type": "Kinematics", "absolute": True, "normalize": False, "vehicles_count": 20}
    assert_same_observations(state, config, list(state.controlled_vehicles))
    obs = KinematicsObserver(state, config).observe([ego])[0]
    assert np.float32(other.position[0] + 0.125) in obs[:, 1]
    # The stock code raises KeyError for features that to_dict does not produce; so must we.
    assert_same_observations(state, {"type": "Kinematics", "features": ["x", "speed"]}, [ego], expect_error=True)
    with pytest.raises(KeyError):
        KinematicsObserver(state, {"type": "Kinematics", "features": ["x", "speed"]}).observe([ego])


def test_space_and_missing_road(traffic_states: list[AbstractEnv]) -> None:
    """Same space as stock; without a road both return float64 zeros."""
    state = copy.deepcopy(traffic_states[0])
    for combo in COMBOS[:8]:
        stock = KinematicObservation(state, **_config(combo))
        assert KinematicsObserver(state, _config(combo)).space() == stock.space()
    state.road = None
    config = {"type": "Kinematics", "vehicles_count": 7}
    stock = KinematicObservation(state, **config)
    stock.observer_vehicle = state.controlled_vehicles[0]
    expected = stock.observe()
    (actual,) = KinematicsObserver(state, config).observe(state.controlled_vehicles[:1])
    assert actual.dtype == expected.dtype and np.array_equal(actual, expected)


def test_trig_ufuncs_agree_on_arrays_and_scalars() -> None:
    """Assumption of the vectorised path: array and scalar np.cos/np.sin give the same float64 bits."""
    headings = np.random.default_rng(0).normal(scale=[[0.05], [1.0], [10.0]], size=(3, 3000)).ravel()
    assert np.array_equal(np.cos(headings), [np.cos(float(h)) for h in headings])
    assert np.array_equal(np.sin(headings), [np.sin(float(h)) for h in headings])


def _patch_observation(env: gym.Env, config: dict[str, Any]) -> KinematicsObserver:
    """Make ``env`` observe with a ``KinematicsObserver``, as the project's env module does."""
    unwrapped: AbstractEnv = env.unwrapped  # type: ignore[assignment]
    observer = KinematicsObserver(unwrapped, config)
    original_define_spaces: Callable[[], None] = unwrapped.define_spaces
    multi = unwrapped.config["observation"]["type"] == "MultiAgentObservation"

    class _Observation:
        def observe(self) -> Any:
            obs = observer.observe(unwrapped.controlled_vehicles)
            return tuple(obs) if multi else obs[0]

    def define_spaces() -> None:
        original_define_spaces()
        observer.reset()
        unwrapped.observation_type = _Observation()  # type: ignore[assignment]

    unwrapped.define_spaces = define_spaces  # type: ignore[method-assign]
    return observer


def _assert_obs_equal(expected: Any, actual: Any) -> None:
    """Bitwise equality of single or tuple observations."""
    expected_list = list(expected) if isinstance(expected, tuple) else [expected]
    actual_list = list(actual) if isinstance(actual, tuple) else [actual]
    assert len(expected_list) == len(actual_list)
    for exp, act in zip(expected_list, actual_list, strict=True):
        assert exp.dtype == act.dtype and exp.tobytes() == act.tobytes()


@pytest.mark.parametrize(("order", "multi"), [("sorted", True), ("shuffled", True), ("shuffled", False)], ids=str)
def test_whole_trajectories(order: str, multi: bool) -> None:
    """Two identically seeded envs, stock vs ours, same actions: same observations at every step.

    The second episode has fewer lanes, which changes the lazy default y range: it only matches if the
    per-episode cache is dropped at reset. Shuffling draws from the env RNG, which also spawns traffic.
    """
    observation_config = {"type": "Kinematics", "features": PAPER_FEATURES, "order": order}
    if multi:
        config = _paper_config(observation={"type": "MultiAgentObservation", "observation_config": observation_config})
    else:
        config = {
            "vehicles_count": 12,
            "observation": observation_config,
            "action": {"type": "DiscreteMetaAction"},
        }
    stock_env = gym.make("highway-v0", config=copy.deepcopy(config))
    our_env = gym.make("highway-v0", config=copy.deepcopy(config))
    _patch_observation(our_env, copy.deepcopy(observation_config))
    # Mostly IDLE, with some lane and speed changes.
    actions = np.random.default_rng(7).choice([1, 1, 1, 0, 2, 3, 4], size=(24, 3))
    n_controlled = 3 if multi else 1
    steps = 0
    for episode, lanes in enumerate((4, 2, 3)):
        options = {"config": {"lanes_count": lanes}}
        expected, _ = stock_env.reset(seed=11 + episode, options=options)
        actual, _ = our_env.reset(seed=11 + episode, options=options)
        _assert_obs_equal(expected, actual)
        for step_actions in actions[episode * 8 : (episode + 1) * 8]:
            action: Any = tuple(int(a) for a in step_actions[:n_controlled]) if multi else int(step_actions[0])
            expected, reward_s, term_s, trunc_s, _ = stock_env.step(action)
            actual, reward_o, term_o, trunc_o, _ = our_env.step(action)
            _assert_obs_equal(expected, actual)
            assert (reward_s, term_s, trunc_s) == (reward_o, term_o, trunc_o)
            # Keep stepping after a crash: the crashed scene is still a valid state to compare.
            steps += 1
        assert stock_env.unwrapped.np_random.bit_generator.state == our_env.unwrapped.np_random.bit_generator.state
    assert steps == 24
    stock_env.close()
    our_env.close()


def test_option_grid_is_covered() -> None:
    """The random combinations really exercise every value of every option."""
    for name, values in OPTION_VALUES.items():
        for value in values:
            assert any(combo[name] == value for combo in COMBOS), (name, value)
    assert len({_combo_id(c) for c in COMBOS}) > 20


def test_the_committed_fine_observation_experiment_is_the_tuned_one_with_a_finer_range() -> None:
    import dataclasses
    from pathlib import Path

    from ind_sb3.experiment import load_experiment

    root = Path(__file__).resolve().parents[1] / "experiments"
    fine = load_experiment(root / "light_traffic_fine_obs.yaml")
    tuned = load_experiment(root / "tuned" / "light_traffic_dqn.yaml")
    assert fine.env["observation"]["features_range"] == {
        "x": [-100, 100],
        "y": [-16, 16],
        "vx": [-40, 40],
        "vy": [-40, 40],
    }
    assert fine.tag == "tuned-fine-obs"
    observation = {k: v for k, v in fine.env["observation"].items() if k != "features_range"}
    env = {**fine.env, "observation": observation}
    assert dataclasses.replace(fine, env=env, tag=tuned.tag) == tuned
    assert fine.env["lanes_count"] == 4  # y keeps the default range's half-width on this road: 4 lanes of 4 m
