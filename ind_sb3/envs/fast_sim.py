"""A faster, bit-identical simulation step for one highway-env environment instance.

Nearly all of a highway-env step is the simulation, 15 times per decision: ``Road.act()`` (IDM and
MOBIL for every traffic car, the lane controllers of the controlled cars) and ``Road.step(dt)``
(kinematics, closest-lane search, collision checks over every pair of vehicles). :func:`install`
binds faster ``act`` / ``step`` methods on the ``Road`` *object* of one env, and on every road that
env creates at later resets. They produce the same trajectories as the stock code, bit for bit:
positions, headings, speeds, lanes, targets, timers, actions, crash flags and impacts, with the same
writes in the same order. The simulation draws no random numbers, and neither does this module.

How identity is kept:

* **Same arithmetic.** Every value that reaches the simulation state is computed with the same IEEE
  float64 operations, in the same order, as the stock expression it replaces. Python floats and
  NumPy float64 scalars do the same IEEE arithmetic (``+ - * /``, and ``%`` with the same
  fmod-based remainder), so only interpreter overhead goes away. Transcendental functions and
  ``power`` stay NumPy's scalar ufuncs on the same inputs (``math`` may round differently). Where
  the stock code keeps NumPy scalars (headings, targets), so does this code: types match too.
* **Dot products.** A BLAS dot may fuse a multiply and an add, which rounds differently. Lane
  coordinates are computed without ``np.dot`` only for straight lanes whose direction components are
  0 or +-1: every product is then exact, so the rounded sum is the same however BLAS orders or fuses
  it (each lane is also checked against its stock method once, signed zeros included). The IDM term
  ``np.dot(ego.velocity - front.velocity, ego.direction)`` is still ``np.dot`` on the same values.
* **np.clip on a scalar** (8 us a call) becomes two comparisons giving the same value, NaN and
  signed zeros included; a probe against ``np.clip`` at the first install keeps ``np.clip`` if they
  ever differ.
* **Collisions.** ``Road.step`` calls ``handle_collisions`` for every pair of vehicles (and vehicle
  and object); a call changes nothing unless the stock tests find the two rectangles intersecting now
  or within ``dt``, and then its effects (impact, crashed, hit) depend on the stock translation vector,
  bit for bit, so a bound that decides "overlapping" is not enough. Per frame: the stock sphere
  pre-check for all pairs at once; a separating-axis bound on the rectangles' own axes that skips a
  pair only when it is separated now and over ``dt`` by more than 1e-9 times the coordinates'
  magnitude (:func:`_apart`; the stock computation differs by about 1e-14 of it); then
  ``utils.are_polygons_intersecting`` for all the pairs left at once (:func:`_polygon_tests` on
  :func:`_polygons`), with the same IEEE operations on the same operands, and the effects in the
  stock pair order. The dot products of both stock tests, which BLAS ``ddot`` may compute with a
  fused multiply-add (it does on the CPUs this project ran on), are ``matmul`` calls of a row by a
  column, which NumPy evaluates with the routine ``ndarray.dot`` uses, so they round as in the stock
  code on any CPU; the polygons' rotation is a stacked ``matmul`` of the stock matrices. A probe at
  the first install checks all of this against the stock functions (dot products on inputs where
  fused and unfused arithmetic differ, polygons, whole tests on touching, nearly touching and
  overlapping rectangles). If it fails, the sphere test skips only pairs it rejects with a relative
  margin of 1e-9 and the stock ``handle_collisions`` decides the pairs ``_apart`` leaves. NaN never
  proves anything: unknown entities and NaN results go through the stock code.
* **Caching** only inside one ``act`` call, while positions, headings and speeds are constant: the
  coordinates of every road entity on a lane, and heading cosines and sines, are computed once.
  Targets, which earlier vehicles' decisions change during the same call, are read live.

The stock code runs instead:

* for a road entity whose class is not exactly ``Vehicle``, ``ControlledVehicle``, ``MDPVehicle``,
  ``IDMVehicle``, ``Obstacle`` or ``Landmark`` (e.g. ``AggressiveVehicle``), that overrides a
  mirrored method on the instance, or whose position is not a float64 array of shape (2,): stock
  ``Road.act`` for the whole call, the stock ``step`` for that vehicle, stock ``handle_collisions``
  for its pairs;
* for lanes other than axis-aligned ``StraightLane`` objects, for other road or network classes and
  with ``neighbour_vehicles_connected_lanes``;
* everywhere, when the source of a mirrored highway-env function differs from highway-env 1.12.1,
  which this module reproduces (SHA-256 digests checked at the first install: ``install`` then warns
  and patches nothing), or when a mirrored method has been replaced on its class since (checked at
  every call).

Only instances are patched; highway-env's classes and files are untouched, so other envs in the same
process stay stock. The per-road methods are bound methods of small helper objects, so a
``copy.deepcopy`` of the env (which highway-env supports) drives its own copied road.
"""

from __future__ import annotations

import math
import operator
import warnings
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.road import lane as _lane_module
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle, MDPVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, Obstacle, RoadObject

from ind_sb3.envs.stock_source import source_problems as stock_source_problems

__all__ = ["install", "is_installed"]

#: SHA-256 (first 16 hex digits) of the source of every highway-env function mirrored here or relied
#: upon by the pre-filters, as released in highway-env 1.12.1.
_STOCK_DIGESTS: dict[str, str] = {
    "Road.act": "ce0167736a7ff43f",
    "Road.step": "f8751851df05287f",
    "Road.neighbour_vehicles": "6401966dd2bc7350",
    "RoadNetwork.get_closest_lane_index": "c096c36847553fd0",
    "RoadNetwork.get_lane": "c5ab3a9028b9d5d4",
    "AbstractLane.on_lane": "737440dd0b30c7fd",
    "AbstractLane.is_reachable_from": "75ae04d01e5a7427",
    "AbstractLane.after_end": "e3abae0b2fd4d84f",
    "AbstractLane.distance_with_heading": "d3bfb2b18b4589ad",
    "AbstractLane.local_angle": "7b7f68bcde031101",
    "StraightLane.local_coordinates": "cc85099a835712ba",
    "StraightLane.heading_at": "40d21b3b5c900fc8",
    "StraightLane.width_at": "a3f9e9578226633b",
    "StraightLane.__init__": "3ba0b4f059ee0c45",
    "utils.wrap_to_pi": "603d745ca127a314",
    "utils.not_zero": "f9806f813c24b658",
    "utils.do_every": "6bc9a36388d1e424",
    "utils.are_polygons_intersecting": "4f6d96ef2346ff70",
    "utils.project_polygon": "da8e377e5dbee0db",
    "utils.interval_distance": "d2aec181d04d9016",
    "RoadObject.handle_collisions": "22d09daae961356d",
    "RoadObject._is_colliding": "0855e4f7e45cfac5",
    "RoadObject.polygon": "2ff76f380e68c8f9",
    "RoadObject.direction": "a4c77726611faa88",
    "RoadObject.velocity": "4adf0dc72944ece9",
    "RoadObject.lane_distance_to": "4db4f2b77cf0bdbe",
    "Vehicle.act": "fdb4fe0b64f7e4eb",
    "Vehicle.step": "da2898cee3d632de",
    "Vehicle.clip_actions": "fe72ee0bf6986dac",
    "Vehicle.on_state_update": "2335ae4ab21c22c5",
    "Vehicle.velocity": "8306b4e7bb130034",
    "ControlledVehicle.act": "0112c74c240362c5",
    "ControlledVehicle.follow_road": "64dcd58fe8bf5f73",
    "ControlledVehicle.steering_control": "43c0c692d1dee36c",
    "ControlledVehicle.speed_control": "7f396ad3b09632bd",
    "MDPVehicle.act": "8641588076a2069d",
    "IDMVehicle.act": "c0f254a624d328a2",
    "IDMVehicle.step": "0a9d69d92d9e714f",
    "IDMVehicle.acceleration": "39b9ba61a36409b0",
    "IDMVehicle.desired_gap": "fe6699a416db83f2",
    "IDMVehicle.change_lane_policy": "fd17bcecf4e9a6d3",
    "IDMVehicle.mobil": "b5735ff10b6cde58",
}

_ENTITY_METHODS = (
    "handle_collisions",
    "_is_colliding",
    "polygon",
    "direction",
    "velocity",
    "lane_distance_to",
)
_VEHICLE_METHODS = (*_ENTITY_METHODS, "act", "step", "clip_actions", "on_state_update")
_CONTROLLED_METHODS = (*_VEHICLE_METHODS, "follow_road", "steering_control", "speed_control")
_IDM_METHODS = (*_CONTROLLED_METHODS, "acceleration", "desired_gap", "change_lane_policy", "mobil")
_LANE_METHODS = (
    "local_coordinates",
    "heading_at",
    "width_at",
    "on_lane",
    "is_reachable_from",
    "after_end",
    "distance_with_heading",
    "local_angle",
)

#: Class attributes the fast path mirrors, per class: each must still resolve to the stock object.
_MIRRORED: tuple[tuple[type, tuple[str, ...]], ...] = (
    (Road, ("act", "step", "neighbour_vehicles")),
    (RoadNetwork, ("get_closest_lane_index", "get_lane")),
    (StraightLane, (*_LANE_METHODS, "__init__")),
    (Vehicle, _VEHICLE_METHODS),
    (ControlledVehicle, _CONTROLLED_METHODS),
    (MDPVehicle, _CONTROLLED_METHODS),
    (IDMVehicle, _IDM_METHODS),
    (Obstacle, _ENTITY_METHODS),
    (Landmark, _ENTITY_METHODS),
)
_MIRRORED_UTILS = (
    "wrap_to_pi",
    "not_zero",
    "do_every",
    "are_polygons_intersecting",
    "project_polygon",
    "interval_distance",
)

#: Exact classes the fast ``act``/``step`` handle; anything else (e.g. LinearVehicle) falls back to stock.
_IDM_TYPES = frozenset((IDMVehicle,))
_CONTROLLED_TYPES = frozenset((ControlledVehicle, MDPVehicle))
_VEHICLE_TYPES = frozenset((Vehicle, ControlledVehicle, MDPVehicle, IDMVehicle))
_OBJECT_TYPES = frozenset((Obstacle, Landmark))
_ENTITY_TYPES = _VEHICLE_TYPES | _OBJECT_TYPES
#: Method names that, set on an instance, would shadow what the fast path mirrors.
_INSTANCE_OVERRIDES = frozenset((*_IDM_METHODS, "create_from"))
_LANE_OVERRIDES = frozenset(_LANE_METHODS)

_F8 = np.dtype(np.float64)
#: Relative margin of the collision pre-filters (rounding differences are below 1e-14 relative).
_MARGIN = 1e-9

_stock_state: dict[str, Any] = {}


def _clip_fast(x: Any, lo: Any, hi: Any) -> Any:
    """``np.clip(x, lo, hi)`` for a scalar and ``lo <= hi``: the same value, without the ufunc machinery.

    NumPy returns ``x`` itself when it equals a bound (signed zeros kept) and propagates NaN; so does this.
    """
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def _same_float(a: Any, b: Any) -> bool:
    """Bitwise-level equality of two float values: equal numbers with the same sign of zero, or both NaN."""
    a, b = float(a), float(b)
    if a != a or b != b:
        return a != a and b != b
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def _probe_clip() -> Callable[[Any, Any, Any], Any]:
    """Use :func:`_clip_fast` only if it agrees with ``np.clip`` on the edge cases (else keep ``np.clip``)."""
    nan, inf = float("nan"), float("inf")
    cases = [
        (-0.0, 0.0, 1.0),
        (0.0, -0.0, 1.0),
        (-0.0, -1.0, 0.0),
        (0.0, -1.0, -0.0),
        (nan, -1.0, 1.0),
        (inf, -1.0, 1.0),
        (-inf, -1.0, 1.0),
        (0.5, -1.0, 1.0),
        (2.0, -1.0, 1.0),
        (-2.0, -1.0, 1.0),
        (1.0, -1.0, 1.0),
        (-1.0, -1.0, 1.0),
        (np.float64(40.0), 0, 30),
        (np.float64(-0.0), 0, 30),
        (np.float64(12.5), 0, 30),
        (-7.0, -6.0, 6.0),
        (7.0, -6.0, 6.0),
    ]
    for x, lo, hi in cases:
        if not _same_float(_clip_fast(x, lo, hi), np.clip(x, lo, hi)):
            return np.clip
    return _clip_fast


def _qualified(obj: Any) -> tuple[str, Any]:
    """The digest key (qualified name) and the function behind a class attribute (a property's getter)."""
    func = obj.fget if isinstance(obj, property) else obj
    return str(getattr(func, "__qualname__", "?")), func


def _verify_stock() -> dict[str, Any]:
    """Check once per process that the mirrored highway-env code is the code this module reproduces."""
    if _stock_state:
        return _stock_state
    problems: list[str] = []
    expected: list[tuple[type, str, Any]] = []
    functions: dict[str, Any] = {}
    for owner, names in _MIRRORED:
        for name in names:
            obj = getattr(owner, name, None)
            key, func = _qualified(obj)
            expected.append((owner, name, obj))
            if key not in _STOCK_DIGESTS:
                problems.append(f"{owner.__name__}.{name} resolves to {key}")
            else:
                functions[key] = func
    utils_expected = [(name, getattr(utils, name, None)) for name in _MIRRORED_UTILS]
    functions.update({f"utils.{name}": func for name, func in utils_expected})
    problems += stock_source_problems(functions, _STOCK_DIGESTS)
    if getattr(_lane_module, "wrap_to_pi", None) is not utils.wrap_to_pi:
        problems.append("highway_env.road.lane.wrap_to_pi is not utils.wrap_to_pi")
    _stock_state.update(
        problems=problems,
        expected=tuple(expected),
        utils_expected=tuple(utils_expected),
        clip=_probe_clip(),
        exact_dot=_probe_polygon_tests(),
        exact_polygon=_probe_polygons(),
    )
    return _stock_state


def _pristine() -> bool:
    """Whether every mirrored class attribute and util is still the object verified at install.

    Called twice per simulation frame, so the lookups run in C: ``map(getattr, ...)`` and ``map(operator.is_, ...)``.
    """
    watched = _stock_state.get("watched")
    if watched is None:
        pairs = [*_stock_state["expected"], *((utils, name, func) for name, func in _stock_state["utils_expected"])]
        pairs.append((_lane_module, "wrap_to_pi", utils.wrap_to_pi))
        owners, names, objects = (tuple(column) for column in zip(*pairs, strict=True))
        watched = _stock_state["watched"] = (owners, names, (None,) * len(owners), objects)
    owners, names, defaults, objects = watched
    return all(map(operator.is_, map(getattr, owners, names, defaults), objects))


class _LaneGeometry:
    """Start point and unit vectors of an axis-aligned straight lane, as Python floats."""

    __slots__ = ("d0", "d1", "lane", "q0", "q1", "sx", "sy")

    def __init__(self, lane: StraightLane, start: list[float], direction: list[float], lateral: list[float]):
        self.lane = lane
        self.sx, self.sy = start
        self.d0, self.d1 = direction
        self.q0, self.q1 = lateral

    def local(self, x: float, y: float) -> tuple[float, float]:
        """``lane.local_coordinates`` of the point (x, y): exact products, so the same as ``np.dot``."""
        dx = x - self.sx
        dy = y - self.sy
        # ddot order (0 + x0*y0) + x1*y1; the leading 0.0 also reproduces its signed-zero result.
        return (0.0 + dx * self.d0) + dy * self.d1, (0.0 + dx * self.q0) + dy * self.q1


def _is_vector2(array: Any) -> bool:
    """A float64 NumPy array of shape (2,), the only position/geometry layout the fast path reproduces."""
    return type(array) is np.ndarray and array.shape == (2,) and array.dtype == _F8


def _make_geometry(lane: Any) -> _LaneGeometry | None:
    """Geometry of an unmodified ``StraightLane`` with direction components 0 or +-1, else None."""
    if type(lane) is not StraightLane or not _LANE_OVERRIDES.isdisjoint(vars(lane)):
        return None
    start, direction, lateral = lane.start, lane.direction, lane.direction_lateral
    if not (_is_vector2(start) and _is_vector2(direction) and _is_vector2(lateral)):
        return None
    unit = lateral.tolist() + direction.tolist()
    if any(c not in (0.0, 1.0, -1.0) for c in unit):
        return None
    geometry = _LaneGeometry(lane, start.tolist(), direction.tolist(), lateral.tolist())
    # Cross-check against the stock method, signed zeros included, before trusting the shortcut.
    sx, sy = geometry.sx, geometry.sy
    for point in (
        (sx, sy),
        (-0.0, -0.0),
        (0.0, 0.0),
        (sx + 123.456789, sy - 3.25),
        (sx - 1e-3, sy + 1e-300),
        (sx + 9999.75, sy + 7.999999999),
    ):
        stock = lane.local_coordinates(np.array(point, dtype=np.float64))
        ours = geometry.local(*point)
        if not (_same_float(stock[0], ours[0]) and _same_float(stock[1], ours[1])):
            return None
    return geometry


#: One lane of the network in graph order: (index, lane, fast geometry or None, heading bits).
_LaneRow = tuple[Any, Any, "_LaneGeometry | None", str]


class _ActCache:
    """Per-``act`` snapshot: positions are constant while vehicles decide, so lane coordinates are too."""

    __slots__ = ("columns", "directions", "entities", "index", "landmark", "xs", "ys")

    def __init__(self, entities: list[Any], xs: list[float], ys: list[float]) -> None:
        self.entities = entities
        self.xs = xs
        self.ys = ys
        self.index = {id(e): k for k, e in enumerate(entities)}
        self.landmark = [isinstance(e, Landmark) for e in entities]
        self.columns: dict[int, tuple[list[float], list[float]]] = {}
        self.directions: dict[int, tuple[Any, Any]] = {}


class _FastRoad:
    """The fast ``act`` / ``step`` of one ``Road`` object (bound as instance attributes of that road)."""

    def __init__(self, road: Road) -> None:
        self.road = road
        self._geometries: dict[int, _LaneGeometry | None] = {}
        self._lanes: dict[int, Any] = {}
        self._vetted: dict[int, tuple[Any, int]] = {}
        self._pairs: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    # Caches hold ids of objects of this road; a deep copy or unpickled copy rebuilds its own.
    def __getstate__(self) -> dict[str, Any]:
        return {"road": self.road}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["road"])  # type: ignore[misc]

    # ------------------------------------------------------------------------------------------------------
    # Support checks
    # ------------------------------------------------------------------------------------------------------

    def _geometry(self, lane: Any) -> _LaneGeometry | None:
        key = id(lane)
        if key in self._geometries and self._lanes[key] is lane:
            return self._geometries[key]
        geometry = _make_geometry(lane)
        self._geometries[key] = geometry
        self._lanes[key] = lane  # keeps the lane alive, so its id cannot be reused by another lane
        return geometry

    def _supported(self, entity: Any) -> bool:
        """Exact supported class without instance-level method overrides (cached per entity)."""
        entry = self._vetted.get(id(entity))
        attributes = entity.__dict__
        if entry is not None and entry[0] is entity and entry[1] == len(attributes):
            return True
        if type(entity) not in _ENTITY_TYPES or not _INSTANCE_OVERRIDES.isdisjoint(attributes):
            return False
        # Adding an attribute changes the dict's size, which invalidates this entry.
        self._vetted[id(entity)] = (entity, len(attributes))
        return True

    def _road_ok(self) -> bool:
        road = self.road
        return type(road.network) is RoadNetwork and _pristine()

    # ------------------------------------------------------------------------------------------------------
    # Road.act
    # ------------------------------------------------------------------------------------------------------

    def act(self) -> None:
        """``Road.act()``: every vehicle decides its steering and acceleration (IDM/MOBIL or lane control)."""
        road = self.road
        if not self._road_ok():
            Road.act(road)
            return
        entities = road.vehicles + road.objects
        xs: list[float] = []
        ys: list[float] = []
        for entity in entities:
            position = entity.position
            if not (self._supported(entity) and _is_vector2(position)):
                Road.act(road)
                return
            if type(entity) in _VEHICLE_TYPES and entity.road is not road:
                Road.act(road)
                return
            x, y = position.tolist()
            xs.append(x)
            ys.append(y)
        cache = _ActCache(entities, xs, ys)
        for vehicle in road.vehicles:
            kind = type(vehicle)
            if kind in _IDM_TYPES:
                self._idm_act(cache, vehicle)
            elif kind in _CONTROLLED_TYPES:
                self._controlled_act(cache, vehicle)
            # A plain Vehicle's act(None) keeps its stored action: nothing to do.

    def _coordinates(self, cache: _ActCache, lane: Any, entity: Any) -> tuple[float, float]:
        """``lane.local_coordinates(entity.position)``, from the per-act columns when possible."""
        k = cache.index.get(id(entity))
        if k is None:
            return lane.local_coordinates(entity.position)
        columns = self._columns(cache, lane)
        if columns is None:
            return lane.local_coordinates(entity.position)
        return columns[0][k], columns[1][k]

    def _columns(self, cache: _ActCache, lane: Any) -> tuple[list[float], list[float]] | None:
        """Longitudinal and lateral coordinates of every road entity on ``lane`` (None: not a fast lane)."""
        columns = cache.columns.get(id(lane))
        if columns is not None:
            return columns
        geometry = self._geometry(lane)
        if geometry is None:
            return None
        longitudinal: list[float] = []
        lateral: list[float] = []
        local = geometry.local
        for x, y in zip(cache.xs, cache.ys, strict=True):
            s, r = local(x, y)
            longitudinal.append(s)
            lateral.append(r)
        columns = (longitudinal, lateral)
        cache.columns[id(lane)] = columns
        return columns

    def _direction(self, cache: _ActCache, entity: Any) -> tuple[Any, Any]:
        """The components of ``entity.direction`` (np.cos / np.sin of its heading), once per act."""
        key = id(entity)
        direction = cache.directions.get(key)
        if direction is None:
            heading = entity.heading
            direction = (np.cos(heading), np.sin(heading))
            if key in cache.index:
                cache.directions[key] = direction
        return direction

    def _get_lane(self, lane_index: Any) -> Any:
        """``RoadNetwork.get_lane``, without the call when the lane id is given."""
        _from, _to, _id = lane_index
        if _id is None:
            return self.road.network.get_lane(lane_index)
        return self.road.network.graph[_from][_to][_id]

    def _neighbours(self, cache: _ActCache, vehicle: Any, lane_index: Any = None) -> tuple[Any, Any]:
        """``Road.neighbour_vehicles(vehicle, lane_index)``: the nearest entities ahead and behind."""
        road = self.road
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        if road.neighbour_vehicles_connected_lanes:
            return Road.neighbour_vehicles(road, vehicle, lane_index)
        lane = road.network.get_lane(lane_index)
        k_self = cache.index.get(id(vehicle))
        columns = self._columns(cache, lane)
        if columns is None or k_self is None:
            return Road.neighbour_vehicles(road, vehicle, lane_index)
        longitudinal, lateral = columns
        s = longitudinal[k_self]
        # AbstractLane.on_lane(position, s_v, lat_v, margin=1) with StraightLane.width_at = width
        half_width = lane.width / 2 + 1
        start = -lane.VEHICLE_LENGTH
        end = lane.length + lane.VEHICLE_LENGTH
        s_front = s_rear = None
        v_front = v_rear = None
        landmark = cache.landmark
        for k, v in enumerate(cache.entities):
            if v is vehicle or landmark[k]:
                continue
            s_v = longitudinal[k]
            if not (abs(lateral[k]) <= half_width and start <= s_v < end):
                continue
            # The stock `s_v += 0` can only turn -0.0 into 0.0, which no comparison below distinguishes.
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front = s_v
                v_front = v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear = s_v
                v_rear = v
        return v_front, v_rear

    def _lane_distance(self, cache: _ActCache, ego: Any, other: Any) -> Any:
        """``ego.lane_distance_to(other)`` along ego's current lane."""
        if not other:
            return np.nan
        lane = ego.lane
        return self._coordinates(cache, lane, other)[0] - self._coordinates(cache, lane, ego)[0]

    def _follow_road(self, cache: _ActCache, vehicle: Any) -> None:
        """``ControlledVehicle.follow_road``: switch to the next lane at the end of the target lane."""
        lane = self._get_lane(vehicle.target_lane_index)
        if self._geometry(lane) is None:
            after_end = lane.after_end(vehicle.position)
        else:
            after_end = self._coordinates(cache, lane, vehicle)[0] > lane.length - lane.VEHICLE_LENGTH / 2
        if after_end:
            road = self.road
            vehicle.target_lane_index = road.network.next_lane(
                vehicle.target_lane_index,
                route=vehicle.route,
                position=vehicle.position,
                np_random=road.np_random,
            )

    def _steering_control(self, cache: _ActCache, vehicle: Any, target_lane_index: Any) -> float:
        """``ControlledVehicle.steering_control``, same operations in the same order."""
        clip = _stock_state["clip"]
        target_lane = self._get_lane(target_lane_index)
        lane_coords = self._coordinates(cache, target_lane, vehicle)
        speed = vehicle.speed
        lane_next_coords = lane_coords[0] + speed * vehicle.TAU_PURSUIT
        lane_future_heading = target_lane.heading_at(lane_next_coords)
        lateral_speed_command = -vehicle.KP_LATERAL * lane_coords[1]
        heading_command = np.arcsin(clip(lateral_speed_command / utils.not_zero(speed), -1, 1))
        heading_ref = lane_future_heading + clip(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate_command = vehicle.KP_HEADING * utils.wrap_to_pi(heading_ref - vehicle.heading)
        slip_angle = np.arcsin(clip(vehicle.LENGTH / 2 / utils.not_zero(speed) * heading_rate_command, -1, 1))
        steering_angle = np.arctan(2 * np.tan(slip_angle))
        steering_angle = clip(steering_angle, -vehicle.MAX_STEERING_ANGLE, vehicle.MAX_STEERING_ANGLE)
        return float(steering_angle)

    def _controlled_act(self, cache: _ActCache, vehicle: Any) -> None:
        """``MDPVehicle.act()`` / ``ControlledVehicle.act()`` without a high-level action."""
        self._follow_road(cache, vehicle)
        action = {
            "steering": self._steering_control(cache, vehicle, vehicle.target_lane_index),
            "acceleration": vehicle.KP_A * (vehicle.target_speed - vehicle.speed),
        }
        action["steering"] = _stock_state["clip"](
            action["steering"], -vehicle.MAX_STEERING_ANGLE, vehicle.MAX_STEERING_ANGLE
        )
        vehicle.action = action

    def _idm_act(self, cache: _ActCache, vehicle: Any) -> None:
        """``IDMVehicle.act()``: MOBIL lane changes, lateral control, IDM acceleration."""
        if vehicle.crashed:
            return
        clip = _stock_state["clip"]
        action: dict[str, Any] = {}
        self._follow_road(cache, vehicle)
        if vehicle.enable_lane_change:
            self._change_lane_policy(cache, vehicle)
        action["steering"] = self._steering_control(cache, vehicle, vehicle.target_lane_index)
        action["steering"] = clip(action["steering"], -vehicle.MAX_STEERING_ANGLE, vehicle.MAX_STEERING_ANGLE)
        front_vehicle, _ = self._neighbours(cache, vehicle, vehicle.lane_index)
        action["acceleration"] = self._acceleration(cache, vehicle, vehicle, front_vehicle)
        if vehicle.lane_index != vehicle.target_lane_index:
            front_vehicle, _ = self._neighbours(cache, vehicle, vehicle.target_lane_index)
            target_idm_acceleration = self._acceleration(cache, vehicle, vehicle, front_vehicle)
            action["acceleration"] = min(action["acceleration"], target_idm_acceleration)
        action["acceleration"] = clip(action["acceleration"], -vehicle.ACC_MAX, vehicle.ACC_MAX)
        vehicle.action = action

    def _acceleration(self, cache: _ActCache, idm: Any, ego_vehicle: Any, front_vehicle: Any) -> Any:
        """``idm.acceleration(ego_vehicle, front_vehicle)`` (the rear vehicle is unused by the stock code)."""
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None:
            ego_target_speed = _stock_state["clip"](ego_target_speed, 0, ego_vehicle.lane.speed_limit)
        acceleration = idm.COMFORT_ACC_MAX * (
            1 - np.power(max(ego_vehicle.speed, 0) / abs(utils.not_zero(ego_target_speed)), idm.DELTA)
        )
        if front_vehicle:
            d = self._lane_distance(cache, ego_vehicle, front_vehicle)
            acceleration -= idm.COMFORT_ACC_MAX * np.power(
                self._desired_gap(cache, idm, ego_vehicle, front_vehicle) / utils.not_zero(d), 2
            )
        return acceleration

    def _desired_gap(self, cache: _ActCache, idm: Any, ego_vehicle: Any, front_vehicle: Any) -> Any:
        """``idm.desired_gap(ego_vehicle, front_vehicle)`` (projected)."""
        d0 = idm.DISTANCE_WANTED
        tau = idm.TIME_WANTED
        ab = -idm.COMFORT_ACC_MAX * idm.COMFORT_ACC_MIN
        ego_cos, ego_sin = self._direction(cache, ego_vehicle)
        front_cos, front_sin = self._direction(cache, front_vehicle)
        ego_speed, front_speed = ego_vehicle.speed, front_vehicle.speed
        # The float64 values of `ego.velocity - front.velocity` and `ego.direction`, then np.dot itself.
        relative = np.array(
            (ego_speed * ego_cos - front_speed * front_cos, ego_speed * ego_sin - front_speed * front_sin)
        )
        dv = np.dot(relative, np.array((ego_cos, ego_sin)))
        return d0 + ego_speed * tau + ego_speed * dv / (2 * np.sqrt(ab))

    def _change_lane_policy(self, cache: _ActCache, vehicle: Any) -> None:
        """``IDMVehicle.change_lane_policy``: abort a conflicting change, or consider MOBIL every second."""
        if vehicle.lane_index != vehicle.target_lane_index:
            if vehicle.lane_index[:2] == vehicle.target_lane_index[:2]:
                for v in self.road.vehicles:
                    if (
                        v is not vehicle
                        and v.lane_index != vehicle.target_lane_index
                        and isinstance(v, ControlledVehicle)
                        and v.target_lane_index == vehicle.target_lane_index
                    ):
                        d = self._lane_distance(cache, vehicle, v)
                        d_star = self._desired_gap(cache, vehicle, vehicle, v)
                        if 0 < d < d_star:
                            vehicle.target_lane_index = vehicle.lane_index
                            break
            return
        if not utils.do_every(vehicle.LANE_CHANGE_DELAY, vehicle.timer):
            return
        vehicle.timer = 0
        network = self.road.network
        for lane_index in network.side_lanes(vehicle.lane_index):
            lane = network.get_lane(lane_index)
            if self._geometry(lane) is None:
                reachable = lane.is_reachable_from(vehicle.position)
            elif lane.forbidden:
                reachable = False
            else:
                longitudinal, lateral = self._coordinates(cache, lane, vehicle)
                end = lane.length + lane.VEHICLE_LENGTH
                reachable = abs(lateral) <= 2 * lane.width and 0 <= longitudinal < end
            if not reachable:
                continue
            if abs(vehicle.speed) < 1:
                continue
            if self._mobil(cache, vehicle, lane_index):
                vehicle.target_lane_index = lane_index

    def _mobil(self, cache: _ActCache, vehicle: Any, lane_index: Any) -> bool:
        """``IDMVehicle.mobil(lane_index)``: is the change safe for the new follower, and worth it?"""
        new_preceding, new_following = self._neighbours(cache, vehicle, lane_index)
        new_following_a = self._acceleration(cache, vehicle, new_following, new_preceding)
        new_following_pred_a = self._acceleration(cache, vehicle, new_following, vehicle)
        if new_following_pred_a < -vehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED:
            return False
        old_preceding, old_following = self._neighbours(cache, vehicle)
        self_pred_a = self._acceleration(cache, vehicle, vehicle, new_preceding)
        if vehicle.route and vehicle.route[0][2] is not None:
            target = vehicle.target_lane_index[2]
            wrong_direction = np.sign(lane_index[2] - target) != np.sign(vehicle.route[0][2] - target)
            if wrong_direction or self_pred_a < -vehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED:
                return False
        else:
            self_a = self._acceleration(cache, vehicle, vehicle, old_preceding)
            old_following_a = self._acceleration(cache, vehicle, old_following, vehicle)
            old_following_pred_a = self._acceleration(cache, vehicle, old_following, old_preceding)
            followers = new_following_pred_a - new_following_a + old_following_pred_a - old_following_a
            jerk = self_pred_a - self_a + vehicle.POLITENESS * followers
            if jerk < vehicle.LANE_CHANGE_MIN_ACC_GAIN:
                return False
        return True

    # ------------------------------------------------------------------------------------------------------
    # Road.step
    # ------------------------------------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """``Road.step(dt)``: integrate every vehicle, then resolve collisions in the stock pair order."""
        road = self.road
        if not self._road_ok():
            Road.step(road, dt)
            return
        table: list[_LaneRow] = []
        for _from, to_dict in road.network.graph.items():
            for _to, lanes in to_dict.items():
                for _id, lane in enumerate(lanes):
                    geometry = self._geometry(lane)
                    # Lanes with bitwise-equal headings give the same angle term in the closest-lane search.
                    key = "" if geometry is None else float(lane.heading).hex()
                    table.append(((_from, _to, _id), lane, geometry, key))
        for vehicle in road.vehicles:
            if (
                type(vehicle) in _VEHICLE_TYPES
                and vehicle.road is road
                and self._supported(vehicle)
                and _is_vector2(vehicle.position)
            ):
                if type(vehicle) in _IDM_TYPES:
                    vehicle.timer += dt
                self._kinematics(vehicle, dt, table)
            else:
                vehicle.step(dt)
        self._collisions(dt)

    def _kinematics(self, vehicle: Any, dt: float, table: list[_LaneRow]) -> None:
        """``Vehicle.step(dt)``: clip the action, integrate the bicycle model, update the current lane."""
        action = vehicle.action
        # Vehicle.clip_actions
        if vehicle.crashed:
            action["steering"] = 0
            action["acceleration"] = -1.0 * vehicle.speed
        action["steering"] = float(action["steering"])
        action["acceleration"] = float(action["acceleration"])
        speed = vehicle.speed
        if speed > vehicle.MAX_SPEED:
            action["acceleration"] = min(action["acceleration"], 1.0 * (vehicle.MAX_SPEED - speed))
        elif speed < vehicle.MIN_SPEED:
            action["acceleration"] = max(action["acceleration"], 1.0 * (vehicle.MIN_SPEED - speed))

        beta = np.arctan(1 / 2 * np.tan(action["steering"]))
        heading = vehicle.heading
        position = vehicle.position
        x, y = position.tolist()
        # position += (speed * [cos, sin]) * dt, element by element, in place like the stock `+=`
        position[0] = x + speed * np.cos(heading + beta) * dt
        position[1] = y + speed * np.sin(heading + beta) * dt
        if vehicle.impact is not None:
            position += vehicle.impact
            vehicle.crashed = True
            vehicle.impact = None
        vehicle.heading = heading + speed * np.sin(beta) / (vehicle.LENGTH / 2) * dt
        vehicle.speed = speed + action["acceleration"] * dt

        # Vehicle.on_state_update
        if vehicle.road:
            lane_index, lane = self._closest_lane(vehicle, table)
            vehicle.lane_index = lane_index
            vehicle.lane = lane
            if vehicle.road.record_history:
                vehicle.history.appendleft(vehicle.create_from(vehicle))

    def _closest_lane(self, vehicle: Any, table: list[_LaneRow]) -> tuple[Any, Any]:
        """``RoadNetwork.get_closest_lane_index(position, heading)`` and that lane."""
        position = vehicle.position
        heading = vehicle.heading
        if heading is None:
            index = self.road.network.get_closest_lane_index(position, heading)
            return index, self._get_lane(index)
        x, y = position.tolist()
        best = None
        best_index = best_lane = None
        last_heading = ""
        angle: Any = None
        for lane_index, lane, geometry, heading_key in table:
            if geometry is None:
                distance = lane.distance_with_heading(position, heading)
            else:
                # AbstractLane.distance_with_heading with geometry.local inlined
                dx = x - geometry.sx
                dy = y - geometry.sy
                s = (0.0 + dx * geometry.d0) + dy * geometry.d1
                r = (0.0 + dx * geometry.q0) + dy * geometry.q1
                # np.abs(lane.local_angle(heading, s)) depends on the lane's heading only: computed once for
                # consecutive lanes with the same heading bits.
                if heading_key != last_heading:
                    angle = abs(_lane_module.wrap_to_pi(heading - lane.heading_at(s)))
                    last_heading = heading_key
                distance = abs(r) + max(s - lane.length, 0) + max(0 - s, 0) + 1.0 * angle
            if distance != distance:  # np.argmin returns the first NaN
                return lane_index, lane
            if best is None or distance < best:
                best = distance
                best_index, best_lane = lane_index, lane
        return best_index, best_lane

    def _collisions(self, dt: float) -> None:
        """The collision loops of ``Road.step``, with the stock effect for every pair, in the stock order."""
        road = self.road
        vehicles = road.vehicles
        n_vehicles = len(vehicles)
        entities = vehicles + road.objects if road.objects else vehicles
        n = len(entities)
        if n_vehicles == 0 or n < 2:
            return
        table, known, flags = self._entity_table(entities)
        # Pairs of the stock loops, in order: vehicle i with every later vehicle, then every object.
        pairs = self._pairs.get((n, n_vehicles))
        if pairs is None:
            rows, cols = np.triu_indices(n, k=1, m=n)
            in_loops = rows < n_vehicles
            pairs = self._pairs[(n, n_vehicles)] = (rows[in_loops], cols[in_loops])
        rows, cols = pairs
        exact = _stock_state["exact_dot"]
        data = np.array(table)
        # other.position - self.position, and the stock threshold (self.diagonal + other.diagonal) / 2 + self.speed * dt
        offsets = data[cols, :2] - data[rows, :2]
        diagonals, speeds = data[:, 4], data[:, 3]
        threshold = (diagonals[rows] + diagonals[cols]) / 2 + speeds[rows] * dt
        if exact:
            # The stock sphere test, norm(offset) > threshold, with the stock dot (see _polygon_tests). NaN
            # (unknown entities) compares false: those pairs go on to the stock code.
            near = ~(np.sqrt(np.matmul(offsets[:, None, :], offsets[:, :, None])[:, 0, 0]) > threshold)
        else:
            # Skip only pairs the stock sphere test rejects with a relative margin.
            squared = offsets[:, 0] * offsets[:, 0] + offsets[:, 1] * offsets[:, 1]
            near = ~((threshold < 0) | (squared * (1 - _MARGIN) > (np.abs(threshold) + _MARGIN) ** 2))
        candidates = np.flatnonzero(near)
        if candidates.size == 0:
            return
        xs, ys, headings, speed_list, _, half_lengths, half_widths = (list(c) for c in zip(*table, strict=True))
        trig: dict[int, tuple[float, float]] = {}
        # In the stock order: (i, j, -1) for a stock handle_collisions call, (i, j, k) for pair k of the batch.
        plan: list[tuple[int, int, int]] = []
        batch: list[tuple[int, int]] = []
        for i, j in zip(rows[candidates].tolist(), cols[candidates].tolist(), strict=True):
            first, other = entities[i], entities[j]
            if not (known[i] and known[j]) or other is first:
                plan.append((i, j, -1))
                continue
            (check_i, collidable_i), (check_j, collidable_j) = flags[i], flags[j]
            # handle_collisions returns before any test for these
            if not (check_i or check_j) or not (collidable_i and collidable_j):
                continue
            if _apart(i, j, xs, ys, headings, speed_list, half_lengths, half_widths, trig, dt):
                continue
            if exact:
                plan.append((i, j, len(batch)))
                batch.append((i, j))
            else:
                plan.append((i, j, -1))
        results = self._polygon_batch(entities, batch, headings, speed_list, dt) if batch else None
        for i, j, k in plan:
            first, other = entities[i], entities[j]
            if k < 0 or results is None:
                first.handle_collisions(other, dt)
                continue
            intersecting, will_intersect, translations = results
            will = bool(will_intersect[k])
            _apply_collision(first, other, bool(intersecting[k]), will, translations[k].copy() if will else None)

    def _entity_table(self, entities: list[Any]) -> tuple[list[tuple[float, ...]], list[bool], list[tuple[bool, bool]]]:
        """Per entity: (x, y, heading, speed, diagonal, half length, half width), NaN for an entity the batch cannot
        read (it goes to the stock code); whether it is known; its (check_collisions, collidable) flags."""
        nan_row = (math.nan,) * 7
        table = []
        known: list[bool] = []
        flags: list[tuple[bool, bool]] = []
        for entity in entities:
            position = entity.position
            row: tuple[float, ...] = nan_row
            flag = (True, True)
            if self._supported(entity) and _is_vector2(position):
                try:
                    x, y = position.tolist()
                    values = (
                        x,
                        y,
                        float(entity.heading),
                        float(entity.speed),
                        float(entity.diagonal),
                        entity.LENGTH / 2,
                        entity.WIDTH / 2,
                    )
                    if all(map(math.isfinite, values)) and values[5] > 0 and values[6] > 0:
                        row = values
                        flag = (bool(entity.check_collisions), bool(entity.collidable))
                except (TypeError, ValueError, OverflowError):
                    pass
            table.append(row)
            known.append(row is not nan_row)
            flags.append(flag)
        return table, known, flags

    @staticmethod
    def _polygon_batch(
        entities: list[Any], batch: list[tuple[int, int]], headings: list[float], speeds: list[float], dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:func:`_polygon_tests` on the stock ``polygon()`` and ``velocity * dt`` of the entities in ``batch``.

        Collision effects (impact, crashed, hit) change neither, so every pair of a frame is tested at once
        before the effects are applied in the stock order.
        """
        slots: dict[int, int] = {}
        for pair in batch:
            for k in pair:
                slots.setdefault(k, len(slots))
        involved = [entities[k] for k in slots]
        pairs = np.array([(slots[i], slots[j]) for i, j in batch])
        if not _stock_state["exact_polygon"]:
            polygons = np.array([entity.polygon() for entity in involved])
            displacements = np.array([entity.velocity * dt for entity in involved])
            return _polygon_tests(polygons, displacements, pairs)
        # np.cos / np.sin of each heading, as RoadObject.polygon() and .direction compute them
        trig = np.array([(np.cos(headings[k]), np.sin(headings[k])) for k in slots])
        sizes = np.array([(entity.LENGTH, entity.WIDTH) for entity in involved], dtype=np.float64)
        positions = np.array([entity.position for entity in involved])
        polygons = _polygons(positions, trig[:, 0], trig[:, 1], sizes[:, 0], sizes[:, 1])
        # velocity * dt = (speed * direction) * dt
        displacements = (np.array([speeds[k] for k in slots])[:, None] * trig) * dt
        return _polygon_tests(polygons, displacements, pairs)


def _polygons(
    positions: np.ndarray, cos: np.ndarray, sin: np.ndarray, lengths: np.ndarray, widths: np.ndarray
) -> np.ndarray:
    """``RoadObject.polygon()`` of many entities at once, with the stock operations: the same corner array and
    rotation matrix per entity, one stacked ``matmul`` (the stock ``rotation @ points`` per matrix, same
    layouts; checked at the first install by :func:`_probe_polygons`), then the translation and the closing row.
    """
    half_lengths, half_widths = lengths / 2, widths / 2
    corners = np.empty((len(positions), 4, 2))
    corners[:, 0, 0] = corners[:, 1, 0] = -half_lengths
    corners[:, 2, 0] = corners[:, 3, 0] = +half_lengths
    corners[:, 0, 1] = corners[:, 3, 1] = -half_widths
    corners[:, 1, 1] = corners[:, 2, 1] = +half_widths
    rotations = np.empty((len(positions), 2, 2))
    rotations[:, 0, 0] = rotations[:, 1, 1] = cos
    rotations[:, 0, 1] = -sin
    rotations[:, 1, 0] = sin
    points = np.matmul(rotations, corners.transpose(0, 2, 1)).transpose(0, 2, 1) + positions[:, None, :]
    return np.concatenate((points, points[:, :1]), axis=1)


def _apart(
    i: int,
    j: int,
    xs: list[float],
    ys: list[float],
    headings: list[float],
    speeds: list[float],
    half_lengths: list[float],
    half_widths: list[float],
    trig: dict[int, tuple[float, float]],
    dt: float,
) -> bool:
    """Whether the stock separating-axis test certainly finds the pair apart now and over ``dt``.

    The stock test (``utils.are_polygons_intersecting``) projects both rectangles, and the first one
    swept by the relative displacement, on the edge normals of both: the rectangles' own axes, so four
    axes suffice (a gap does not depend on the axis sign). We compute the projections analytically,
    with our own rounding, and require both separations to exceed a margin far above any rounding
    difference between the two computations.
    """
    for k in (i, j):
        if k not in trig:
            trig[k] = (math.cos(headings[k]), math.sin(headings[k]))
    ci, si = trig[i]
    cj, sj = trig[j]
    ux, uy = xs[j] - xs[i], ys[j] - ys[i]
    vx = speeds[i] * ci * dt - speeds[j] * cj * dt
    vy = speeds[i] * si * dt - speeds[j] * sj * dt
    li, wi, lj, wj = half_lengths[i], half_widths[i], half_lengths[j], half_widths[j]
    scale = max(abs(xs[i]), abs(ys[i]), abs(xs[j]), abs(ys[j])) + li + wi + lj + wj + abs(vx) + abs(vy) + 1.0
    tolerance = _MARGIN * scale
    static = swept = False
    for ax, ay in ((ci, si), (-si, ci), (cj, sj), (-sj, cj)):
        # interval of j relative to i's centre, half-extents of both rectangles along the axis
        centre = ux * ax + uy * ay
        radius = (
            li * abs(ci * ax + si * ay)
            + wi * abs(-si * ax + ci * ay)
            + lj * abs(cj * ax + sj * ay)
            + wj * abs(-sj * ax + cj * ay)
        )
        gap = abs(centre) - radius
        if gap > tolerance:
            static = True
        # i's interval extended by its relative displacement towards either side
        projection = vx * ax + vy * ay
        low, high = min(projection, 0.0), max(projection, 0.0)
        swept_gap = max(centre - high, low - centre) - radius
        if swept_gap > tolerance:
            swept = True
        if static and swept:
            return True
    return False


def _polygon_tests(
    polygons: np.ndarray, displacements: np.ndarray, pairs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``utils.are_polygons_intersecting`` for many pairs at once, with the stock result bit for bit.

    Pair ``k`` is ``are_polygons_intersecting(polygons[i], polygons[j], displacements[i], displacements[j])``
    with ``i, j = pairs[k]``. Every value the stock function computes is computed here by the same IEEE
    operation on the same operands: elementwise ufuncs for the edge normals, the division by the norm, the
    interval arithmetic and the translation; and every dot product (``p.dot(axis)``, ``np.linalg.norm``, which
    is ``sqrt(x.dot(x))``, and the two ``.dot`` calls of the loop) is a ``matmul`` of a row by a column, which
    NumPy evaluates with the very routine ``ndarray.dot`` calls (``DOUBLE_dot``, i.e. BLAS ``ddot``), so that a
    fused multiply-add in it rounds here as it does in the stock code. :func:`_probe_polygon_tests` checks this
    at the first install (else the stock function runs). The centre difference is the in-order sum of four rows
    over 4, as ``a[:-1].mean(axis=0)`` computes it (probed too).

    The stock loop stops early only when both flags have turned False, the (False, False, None) result;
    otherwise it visits all eight edges and keeps the first edge with the smallest ``abs(distance)`` (which
    ``argmin`` returns). Zero signs of projections cannot reach the results: they only meet comparisons,
    subtractions whose results meet comparisons, and ``abs``. NaN could (NumPy's min, max and argmin propagate
    it, the stock comparisons skip it): where one appears, or a norm is zero, the stock code must decide.

    :param polygons: (M, 5, 2) ``RoadObject.polygon()`` arrays
    :param displacements: (M, 2) ``velocity * dt`` per polygon
    :param pairs: (K, 2) indices of each pair's first polygon (the stock ``self``) and second (``other``)
    :return: intersecting (K,), will_intersect (K,) and the translation (K, 2) (meaningful where
        will_intersect), or None when the stock function would meet a zero norm or a NaN
    """
    count = len(pairs)
    both = polygons[pairs]  # (K, 2, 5, 2): the points of a, then of b
    # Edge normals in the stock order, the four edges of a then of b: [-p2[1] + p1[1], p2[0] - p1[0]]
    edges = np.empty((count, 2, 4, 2))
    edges[..., 0] = -both[:, :, 1:, 1] + both[:, :, :-1, 1]
    np.subtract(both[:, :, 1:, 0], both[:, :, :-1, 0], out=edges[..., 1])
    normals = edges.reshape(count, 8, 2)
    norms = np.sqrt(np.matmul(normals[..., None, :], normals[..., :, None])[..., 0])  # (K, 8, 1)
    if not norms.min() > 0:
        return None
    normals /= norms
    # Rows to project on every normal: the five points of a and of b (p.dot(normal)), the centre difference
    # (d.dot(normal)) and the relative displacement (normal.dot(displacement_a - displacement_b)).
    means = ((both[:, :, 0] + both[:, :, 1]) + both[:, :, 2]) + both[:, :, 3]
    means /= 4
    moved = displacements[pairs]
    extra = np.empty((count, 2, 2))
    np.subtract(means[:, 0], means[:, 1], out=extra[:, 0])
    np.subtract(moved[:, 0], moved[:, 1], out=extra[:, 1])
    rows = np.concatenate((both.reshape(count, 10, 2), extra), axis=1)
    dots = np.matmul(rows[:, None, :, None, :], normals[:, :, None, :, None])[..., 0, 0]  # (K, 8, 12)
    if not math.isfinite(dots.sum()):
        return None
    projected = dots[..., :10].reshape(count, 8, 2, 5)
    lows, highs = projected.min(axis=-1), projected.max(axis=-1)
    min_a, min_b, max_a, max_b = lows[..., 0], lows[..., 1], highs[..., 0], highs[..., 1]
    side, velocity_projection = dots[..., 10], dots[..., 11]
    # utils.interval_distance before, and after extending a's interval by the velocity projection
    static = np.where(min_a < min_b, min_b - max_a, min_a - max_b)
    negative = velocity_projection < 0
    low = np.where(negative, min_a + velocity_projection, min_a)
    high = np.where(negative, max_a, max_a + velocity_projection)
    swept = np.where(low < min_b, min_b - high, low - max_b)
    intersecting = ~(static > 0).any(axis=1)
    will_intersect = ~(swept > 0).any(axis=1)
    distances = np.abs(swept)
    best = distances.argmin(axis=1)
    chosen = np.arange(count), best
    axes = np.where((side[chosen] > 0)[:, None], normals[chosen], -normals[chosen])
    return intersecting, will_intersect, distances[chosen][:, None] * axes


def _polygons_intersecting(a: Any, b: Any, dvx: float, dvy: float) -> tuple[bool, bool, np.ndarray | None] | None:
    """One pair through :func:`_polygon_tests`: ``utils.are_polygons_intersecting(a, b, da, db)`` with
    ``dv = da - db``, or None where the stock code must decide."""
    polygons = np.array((a, b), dtype=np.float64)
    result = _polygon_tests(polygons, np.array(((dvx, dvy), (0.0, 0.0))), np.array([[0, 1]]))
    if result is None:
        return None
    intersecting, will_intersect, translations = result
    return bool(intersecting[0]), bool(will_intersect[0]), translations[0].copy() if will_intersect[0] else None


def _apply_collision(
    first: Any, other: Any, intersecting: bool, will_intersect: bool, transition: np.ndarray | None
) -> None:
    """The effects of ``RoadObject.handle_collisions`` once ``_is_colliding`` has answered."""
    if will_intersect and first.solid and other.solid:
        if isinstance(other, Obstacle):
            first.impact = transition
        elif isinstance(first, Obstacle):
            other.impact = transition
        else:
            first.impact = transition / 2  # type: ignore[operator]
            other.impact = -transition / 2  # type: ignore[operator]
    if intersecting:
        if first.solid and other.solid:
            first.crashed = True
            other.crashed = True
        if not first.solid:
            first.hit = True
        if not other.solid:
            other.hit = True


def _probe_polygon_tests() -> bool:
    """Whether the batched dot products of :func:`_polygon_tests` (and the sphere test) round like ``ndarray.dot``.

    First the elementary operations, on inputs for which an unfused sum and a fused multiply-add in either order
    give three different results: ``matmul`` of a row by a column against ``ndarray.dot`` and
    ``np.linalg.norm``, in the layouts used (fresh vectors, rows of polygon arrays, broadcast normals), and
    the in-order mean of four rows against ``a[:-1].mean(axis=0)``. Then whole tests against
    ``utils.are_polygons_intersecting``, bit for bit, on rectangles near contact: rotated, parallel, touching,
    1e-9 apart or overlapping.
    """

    def fused(x: float, y: float, z: float) -> float:
        return float(Fraction(x) * Fraction(y) + Fraction(z))

    rng = np.random.default_rng(20240613)
    left: list[np.ndarray] = []
    right: list[np.ndarray] = []
    while len(left) < 64:
        u = rng.normal(size=2) * 10.0 ** rng.uniform(-2, 4)
        v = rng.normal(size=2)
        plain = (0.0 + u[0] * v[0]) + u[1] * v[1]
        if len({plain, fused(u[1], v[1], u[0] * v[0]), fused(u[0], v[0], u[1] * v[1])}) == 3:
            left.append(u)
            right.append(v)
    us, vs = np.array(left), np.array(right)
    batched = np.matmul(us[:, None, :], vs[:, :, None])[:, 0, 0]
    norms = np.sqrt(np.matmul(us[:, None, :], us[:, :, None])[:, 0, 0])
    for k in range(len(us)):
        if batched[k] != us[k].dot(vs[k]) or batched[k] != vs[k].dot(us[k]) or norms[k] != np.linalg.norm(us[k]):
            return False
    # rows of (5, 2) arrays against broadcast normals, as in _polygon_tests
    points, normals = us[:60].reshape(12, 5, 2), vs[:48].reshape(12, 4, 2)
    broadcast = np.matmul(points[:, None, :, None, :], normals[:, :, None, :, None])[..., 0, 0]
    for k, e, p in np.ndindex(*broadcast.shape):
        if broadcast[k, e, p] != points[k, p].dot(normals[k, e]):
            return False
    rows = np.array([[1e16, 3.0], [1.0, 1e-8], [-1e16, -3.0], [1.0, 7.0], [5.0, 5.0]])
    if rows[:-1].mean(axis=0).tolist() != ((((rows[0] + rows[1]) + rows[2]) + rows[3]) / 4).tolist():
        return False
    return _probe_whole_tests(rng)


def _probe_whole_tests(rng: np.random.Generator) -> bool:
    """:func:`_polygon_tests` against ``utils.are_polygons_intersecting`` on near-contact pairs (see above)."""

    class Box:
        LENGTH, WIDTH = 5.0, 2.0

        def __init__(self, x: float, y: float, heading: float) -> None:
            self.position = np.array((x, y))
            self.heading = heading

    boxes = []
    for k in range(48):
        x, y, heading = rng.uniform(0, 2000), rng.uniform(-2, 14), rng.normal(0, 0.3) if k % 3 else 0.0
        other = heading if k % 2 else heading + rng.normal(0, 0.2)
        # centres along the first box's axis at about a length apart: touching, 1e-9 apart, overlapping
        gap = (0.0, 1e-9, -1e-9, 0.3, -0.3, rng.normal(0, 1))[k % 6]
        step = Box.LENGTH + gap
        boxes.append((Box(x, y, heading), Box(x + step * np.cos(heading), y + step * np.sin(heading), other)))
    polygons = np.array([RoadObject.polygon(box) for pair in boxes for box in pair])
    displacements = rng.normal(0, 2, size=(len(polygons), 2)) * (rng.random((len(polygons), 1)) < 0.7)
    pairs = np.arange(len(polygons)).reshape(-1, 2)
    result = _polygon_tests(polygons, displacements, pairs)
    if result is None:
        return False
    intersecting, will_intersect, translations = result
    outcomes = set()
    for k, (i, j) in enumerate(pairs.tolist()):
        stock = utils.are_polygons_intersecting(polygons[i], polygons[j], displacements[i], displacements[j])
        outcomes.add(stock[:2])
        if (bool(intersecting[k]), bool(will_intersect[k])) != stock[:2]:
            return False
        if stock[1] and translations[k].tobytes() != stock[2].tobytes():
            return False
    return len(outcomes) == 3


def _probe_polygons() -> bool:
    """Whether :func:`_polygons` equals ``RoadObject.polygon()`` bit for bit here, on entities of several sizes,
    headings (zero, right angles, random) and positions."""
    rng = np.random.default_rng(20240614)

    class Box:
        def __init__(self, length: float, width: float, heading: float) -> None:
            self.LENGTH, self.WIDTH = length, width
            self.position = np.array((rng.uniform(-10, 5000), rng.uniform(-5, 20)))
            self.heading = heading

    headings = [0.0, np.pi / 2, -np.pi / 2, np.pi, 1e-12, *rng.normal(0, 1, size=59)]
    boxes = [Box(*[(5.0, 2.0), (2.0, 2.0), (4.5, 1.8)][k % 3], h) for k, h in enumerate(headings)]
    stock = np.array([RoadObject.polygon(box) for box in boxes])
    ours = _polygons(
        np.array([box.position for box in boxes]),
        np.array([np.cos(box.heading) for box in boxes]),
        np.array([np.sin(box.heading) for box in boxes]),
        np.array([box.LENGTH for box in boxes]),
        np.array([box.WIDTH for box in boxes]),
    )
    return stock.dtype == ours.dtype and stock.shape == ours.shape and stock.tobytes() == ours.tobytes()


class _ResetHook:
    """Replaces ``env._reset`` on one env instance: the stock reset, then the fast methods on the new road."""

    def __init__(self, env: Any, previous: Callable[[], None] | None) -> None:
        self.env = env
        self.previous = previous

    def __call__(self) -> None:
        if self.previous is not None:
            self.previous()
        else:
            type(self.env)._reset(self.env)
        _install_road(self.env.road)


def _install_road(road: Any) -> None:
    if type(road) is not Road:
        return
    bound = road.__dict__.get("step")
    if isinstance(getattr(bound, "__self__", None), _FastRoad) and bound.__self__.road is road:
        return
    fast = _FastRoad(road)
    road.act = fast.act
    road.step = fast.step


def is_installed(env: Any) -> bool:
    """Whether :func:`install` has patched ``env`` (the unwrapped highway-env env)."""
    return isinstance(getattr(env, "__dict__", {}).get("_reset"), _ResetHook)


def install(env: Any) -> None:
    """Make the simulation of one highway-env env instance faster, with bit-identical trajectories.

    Idempotent. Patches only ``env`` (its ``_reset``) and the roads it creates (their ``act`` and ``step``);
    every other env in the process stays stock. Does nothing, with a warning, when the installed highway-env
    code differs from the release this module reproduces.

    :param env: the unwrapped highway-env env (``gymnasium.make(...).unwrapped``)
    """
    if is_installed(env):
        return
    state = _verify_stock()
    if state["problems"]:
        warnings.warn(
            "ind_sb3.envs.fast_sim not installed, the simulation stays stock: " + "; ".join(state["problems"]),
            RuntimeWarning,
            stacklevel=2,
        )
        return
    if not hasattr(env, "_reset") or not hasattr(env, "road"):
        raise TypeError(f"expected an unwrapped highway-env env, got {type(env).__name__}")
    env._reset = _ResetHook(env, env.__dict__.get("_reset"))
    if env.road is not None:
        _install_road(env.road)
