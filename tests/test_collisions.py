"""fast_sim's batched collision tests: highway-env's own decision and translation, bit for bit, on every CPU.

The batch replaces ``utils.are_polygons_intersecting`` (and the sphere pre-check) for every pair of a frame. These
tests compare it with highway-env's function on random and adversarial pairs (touching, 1e-9 apart, rotated,
parallel, nested, far from the origin), and whole trajectories with many crashes with and without it.
"""

from __future__ import annotations

import numpy as np
import pytest
from highway_env import utils
from highway_env.vehicle.objects import RoadObject

from ind_sb3.envs import fast_sim
from ind_sb3.envs.multi_agent import make_env

from .helpers import run_pair

DT = 1 / 15


class Box:
    """Just what ``RoadObject.polygon()`` reads."""

    def __init__(self, x: float, y: float, heading: float, length: float = 5.0, width: float = 2.0) -> None:
        self.position = np.array((x, y), dtype=np.float64)
        self.heading = heading
        self.LENGTH, self.WIDTH = length, width


def adversarial_pairs(rng: np.random.Generator) -> list[tuple[Box, Box, np.ndarray, np.ndarray]]:
    """Pairs of boxes with their displacements over one frame, on and near every boundary of the stock test."""
    pairs = []
    for k in range(600):
        x, y = rng.uniform(-50, 3000) * (1e3 if k % 50 == 0 else 1), rng.uniform(-2, 14)
        heading = (0.0, rng.normal(0, 0.3), np.pi / 2, rng.uniform(-np.pi, np.pi))[k % 4]
        other_heading = heading if k % 3 == 0 else heading + rng.normal(0, (0.05, 0.5)[k % 2])
        kind = k % 6
        if kind == 0:  # end to end along the first box's axis: touching, 1e-9 apart or overlapping by 1e-9
            gap = (0.0, 1e-9, -1e-9, 1e-12, -1e-12, 0.0)[k // 6 % 6]
            step = 5.0 + gap
            offset = np.array((np.cos(heading), np.sin(heading))) * step
        elif kind == 1:  # side by side, lateral gap near zero
            gap = (0.0, 1e-9, -1e-9)[k // 6 % 3]
            offset = np.array((-np.sin(heading), np.cos(heading))) * (2.0 + gap)
        elif kind == 2:  # corner to corner
            offset = np.array((5.0, 2.0)) + rng.normal(0, 1e-9, size=2)
            other_heading = heading
        elif kind == 3:  # nested or identical
            offset = rng.normal(0, 0.2, size=2) * (k % 4 != 3)
        else:  # random near contact
            offset = rng.normal(0, 3, size=2) * [2.0, 1.0]
        first = Box(x, y, heading)
        size = (5.0, 2.0) if k % 7 else (2.0, 2.0)  # some obstacles' size
        second = Box(x + offset[0], y + offset[1], other_heading, *size)
        speeds = rng.uniform(0, 30, size=2) * (rng.random(2) < 0.8)
        displacements = [
            speed * np.array((np.cos(box.heading), np.sin(box.heading))) * DT
            for speed, box in zip(speeds, (first, second), strict=True)
        ]
        if k % 11 == 0:  # the relative displacement exactly closes an end-to-end gap
            displacements = [np.array((0.25, 0.0)), np.zeros(2)]
            second = Box(x + 5.25, y, 0.0)
            first.heading = 0.0
        pairs.append((first, second, *displacements))
    return pairs


needs_exact = pytest.mark.skipif(
    not fast_sim._verify_stock()["exact_dot"],
    reason="the startup probe found NumPy's batched dot products differ here: the stock function is used",
)


@needs_exact
@pytest.mark.parametrize("seed", range(3))
def test_batched_tests_match_are_polygons_intersecting(seed):
    """Flags and translation vector bit for bit, for every pair, in both orders of each pair."""
    rng = np.random.default_rng(seed)
    pairs = adversarial_pairs(rng)
    polygons = np.array([RoadObject.polygon(box) for first, second, _, _ in pairs for box in (first, second)])
    displacements = np.array([d for _, _, da, db in pairs for d in (da, db)])
    pairs = np.arange(len(polygons)).reshape(-1, 2)
    outcomes: dict[tuple[bool, bool], int] = {}
    for order in (pairs, pairs[:, ::-1]):
        result = fast_sim._polygon_tests(polygons, displacements, order)
        assert result is not None
        intersecting, will_intersect, translations = result
        for k, (i, j) in enumerate(order.tolist()):
            stock = utils.are_polygons_intersecting(polygons[i], polygons[j], displacements[i], displacements[j])
            assert (bool(intersecting[k]), bool(will_intersect[k])) == stock[:2], k
            if stock[1]:
                assert translations[k].tobytes() == stock[2].tobytes(), (k, translations[k], stock[2])
            outcomes[stock[:2]] = outcomes.get(stock[:2], 0) + 1
    # every outcome of the stock test occurs, each many times
    assert set(outcomes) == {(True, True), (False, True), (False, False)}
    assert min(outcomes.values()) > 50


@needs_exact
def test_exact_touching_and_near_touching_pairs():
    """Axis-aligned boxes touching exactly (the stock test counts touching as intersecting) and 1e-9 apart."""
    for gap, expected in ((0.0, (True, True)), (1e-9, (False, False)), (-1e-9, (True, True))):
        a, b = Box(100.0, 4.0, 0.0), Box(105.0 + gap, 4.0, 0.0)
        polygons = np.array([RoadObject.polygon(a), RoadObject.polygon(b)])
        result = fast_sim._polygon_tests(polygons, np.zeros((2, 2)), np.array([[0, 1]]))
        assert result is not None
        stock = utils.are_polygons_intersecting(polygons[0], polygons[1], np.zeros(2), np.zeros(2))
        assert stock[:2] == expected
        assert (bool(result[0][0]), bool(result[1][0])) == expected
        if expected[1]:
            assert result[2][0].tobytes() == stock[2].tobytes()


@pytest.mark.skipif(not fast_sim._verify_stock()["exact_polygon"], reason="stacked matmul differs here")
def test_batched_polygons_match_roadobject_polygon():
    rng = np.random.default_rng(5)
    boxes = [
        Box(rng.uniform(-100, 1e5), rng.uniform(-5, 20), h, *((5.0, 2.0) if k % 2 else (2.0, 2.0)))
        for k, h in enumerate([0.0, np.pi / 2, -np.pi, 1e-300, *rng.normal(0, 1, size=300)])
    ]
    stock = np.array([RoadObject.polygon(box) for box in boxes])
    ours = fast_sim._polygons(
        np.array([box.position for box in boxes]),
        np.array([np.cos(box.heading) for box in boxes]),
        np.array([np.sin(box.heading) for box in boxes]),
        np.array([box.LENGTH for box in boxes]),
        np.array([box.WIDTH for box in boxes]),
    )
    assert ours.tobytes() == stock.tobytes()


def test_dense_traffic_trajectories_are_bit_identical_through_the_batch(monkeypatch):
    """Many crashes (density 5, more cars), same seeds and actions: identical positions, speeds, headings, crashed
    flags, impacts and RNG state at every step, with the batched tests deciding every pair they can."""
    calls = []
    batched = fast_sim._polygon_tests

    def counting(*args):
        result = batched(*args)
        calls.append(int(result[1].sum()))  # pairs that will intersect: their translation is applied
        return result

    monkeypatch.setattr(fast_sim, "_polygon_tests", counting)
    config = {"vehicles_density": 5, "vehicles_count": 20, "duration": 15}
    fast, slow = make_env(config=config), make_env(config=config, fast_simulation=False)
    stats = run_pair(fast, slow, seeds=[21, 22, 23], episodes=2, max_steps=15, keep_going=True)
    assert stats["crashed"] >= 10
    if fast_sim._verify_stock()["exact_dot"]:
        assert len(calls) > 100 and sum(calls) > 100


def test_stock_fallback_is_bit_identical(monkeypatch):
    """Where the probe fails, pre-filters with margins and the stock handle_collisions decide: identical too."""
    monkeypatch.setitem(fast_sim._verify_stock(), "exact_dot", False)
    monkeypatch.setattr(fast_sim, "_polygon_tests", None)  # must not be called
    config = {"vehicles_density": 5, "vehicles_count": 14, "duration": 10}
    fast, slow = make_env(config=config), make_env(config=config, fast_simulation=False)
    stats = run_pair(fast, slow, seeds=[31], episodes=2, max_steps=10, keep_going=True)
    assert stats["crashed"] >= 4


def test_probe_rejects_a_replica_one_bit_off(monkeypatch):
    """The startup probe compares bits: a translation one ulp off, or a wrong flag, makes it fail."""
    if fast_sim._verify_stock()["exact_dot"]:
        assert fast_sim._probe_whole_tests(np.random.default_rng(0))
    batched = fast_sim._polygon_tests

    def one_ulp_off(*args):
        intersecting, will_intersect, translations = batched(*args)
        return intersecting, will_intersect, np.nextafter(translations, np.inf)

    monkeypatch.setattr(fast_sim, "_polygon_tests", one_ulp_off)
    assert not fast_sim._probe_whole_tests(np.random.default_rng(0))

    def flags_swapped(*args):
        intersecting, will_intersect, translations = batched(*args)
        return will_intersect, intersecting, translations

    monkeypatch.setattr(fast_sim, "_polygon_tests", flags_swapped)
    assert not fast_sim._probe_whole_tests(np.random.default_rng(0))
