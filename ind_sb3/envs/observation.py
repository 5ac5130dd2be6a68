"""Vectorised, pandas-free re-implementation of highway-env's ``KinematicObservation``.

highway-env 1.12.1 builds one pandas ``DataFrame`` per observer per step, which costs about half of the
environment step time in the multi-agent setups of this project. :class:`KinematicsObserver` computes the
same observations with NumPy array operations on arrays gathered once per call for all observers, and
returns arrays that are bit-for-bit equal to the stock ones.

How exactness is kept:

* Every output value is produced by the same IEEE float64 operations, in the same order, as
  ``Vehicle.to_dict`` / ``RoadObject.to_dict`` followed by ``utils.lmap``, ``np.clip`` and the final
  ``astype(float32)`` of the stock code; missing ``to_dict`` keys of road objects (``heading``,
  ``long_off``, ``lat_off``, ``ang_off``) become NaN exactly as with the ``pandas.concat`` of the stock code.
* Values that only steer *decisions* (the perception distance test, the ``see_behind`` test and the
  ordering by ``abs(lane_distance_to)``) are computed vectorised first. Whenever a vectorised value is
  close enough to a decision boundary, or two sort keys are close enough to each other, that the
  vectorised arithmetic (which might differ from ``np.dot``/``np.linalg.norm`` by an ulp when BLAS uses
  FMA) could flip the decision, the exact stock scalar expression is evaluated instead. Ties are broken
  like Python's stable ``sorted``.
* Lanes other than ``StraightLane`` (e.g. sine, circular and poly lanes) or observers that override
  ``lane_distance_to`` get their sort keys from the exact stock scalar call for each candidate.

Options: ``features`` (any subset and order of the ``Vehicle.to_dict`` keys: presence, x, y, vx, vy,
heading, cos_h, sin_h, cos_d, sin_d, long_off, lat_off, ang_off), ``vehicles_count`` (including the odd
stock behaviour of ``vehicles_count=1``, which returns every perceived vehicle), ``features_range``
(custom or lazily computed per observer and per episode), ``absolute``, ``order`` (sorted, shuffled with the
same ``env.np_random.shuffle`` calls, anything else unsorted), ``normalize``, ``clip``, ``see_behind``,
``observe_intentions`` and ``include_obstacles`` are all handled by the vectorised path; ``cos_d``/``sin_d``
and the lane offsets are read from the per-vehicle properties, only for the vehicles actually observed.

Fallback to highway-env's own ``KinematicObservation`` (same results, stock speed):

* statically, when ``features`` contains a name that ``to_dict`` does not produce (the stock code raises
  ``KeyError``) or a duplicated name, or is not a list;
* per call, when a road entity or observer has a class that overrides ``to_dict``, ``velocity`` or
  ``direction``, when a position is not a float64 array of shape (2,) or when a heading is not a Python or
  NumPy float64/int scalar.

* always, when the source of a highway-env function this module reproduces differs from highway-env 1.12.1
  (SHA-256 digests checked once per process; the observer then warns once and uses the stock code).

The vectorised path also assumes that ``np.cos``/``np.sin`` give the same result on an array as on a
scalar, which holds for NumPy's float64 loops and is checked by the tests.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from highway_env import utils
from highway_env.envs.common.observation import KinematicObservation
from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from ind_sb3.envs.stock_source import source_problems as stock_source_problems

if TYPE_CHECKING:
    from highway_env.envs.common.abstract import AbstractEnv

__all__ = ["KinematicsObserver"]

#: Keys of ``Vehicle.to_dict``, i.e. every feature the stock observation can produce.
KINEMATICS_FEATURES: tuple[str, ...] = (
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
)
#: Keys that ``to_dict(origin)`` makes relative to the origin vehicle.
_RELATIVE_KEYS: frozenset[str] = frozenset(("x", "y", "vx", "vy"))
#: Features that need a per-vehicle property call (route or lane geometry), computed only when observed.
_PROPERTY_KEYS: frozenset[str] = frozenset(("cos_d", "sin_d", "long_off", "lat_off", "ang_off"))

_KIND_VEHICLE = 0
_KIND_OBJECT = 1
_KIND_UNSUPPORTED = 2

#: Relative margin under which a vectorised decision value is re-evaluated with the exact stock expression.
#: Vectorised and stock arithmetic differ by at most a few ulps (about 1e-16 relative), so this margin is
#: very safe while being hit only by (near-)exact ties.
_REL_TOL = 1e-9

_HEADING_TYPES: frozenset[type] = frozenset((float, int, np.float64))
_FLOAT64 = np.dtype(np.float64)

_kind_cache: dict[type, int] = {}

#: SHA-256 (first 16 hex digits) of the source of every highway-env function this module reproduces, as released
#: in highway-env 1.12.1: the observation itself, the perception (``close_objects_to``, ``lane_distance_to``)
#: and the per-vehicle values (``to_dict`` and the properties it reads), and the normalisation.
_STOCK_DIGESTS: dict[str, str] = {
    "KinematicObservation.__init__": "2e1ef3c82904affd",
    "KinematicObservation.observe": "bc4a7a71c6c3a8ee",
    "KinematicObservation.normalize_obs": "81370e6f2cc10bb0",
    "KinematicObservation.space": "d2b3552ba5be6497",
    "Road.close_objects_to": "47179eca9acfb7e7",
    "Vehicle.to_dict": "9196357e8d9ad247",
    "Vehicle.velocity": "8306b4e7bb130034",
    "Vehicle.destination_direction": "fe5ff549d2d4fb5a",
    "Vehicle.lane_offset": "9cb254498a1c8cef",
    "RoadObject.to_dict": "ed4d3778d2d84c34",
    "RoadObject.direction": "a4c77726611faa88",
    "RoadObject.lane_distance_to": "4db4f2b77cf0bdbe",
    "utils.lmap": "ed6e74b005122a31",
}


def _reproduced() -> dict[str, Callable[..., Any]]:
    """The installed highway-env functions :data:`_STOCK_DIGESTS` names (property getters for properties)."""

    def function(obj: Any) -> Any:
        return obj.fget if isinstance(obj, property) else obj

    return {
        "KinematicObservation.__init__": KinematicObservation.__init__,
        "KinematicObservation.observe": KinematicObservation.observe,
        "KinematicObservation.normalize_obs": KinematicObservation.normalize_obs,
        "KinematicObservation.space": KinematicObservation.space,
        "Road.close_objects_to": Road.close_objects_to,
        "Vehicle.to_dict": Vehicle.to_dict,
        "Vehicle.velocity": function(vars(Vehicle)["velocity"]),
        "Vehicle.destination_direction": function(vars(Vehicle)["destination_direction"]),
        "Vehicle.lane_offset": function(vars(Vehicle)["lane_offset"]),
        "RoadObject.to_dict": RoadObject.to_dict,
        "RoadObject.direction": function(vars(RoadObject)["direction"]),
        "RoadObject.lane_distance_to": RoadObject.lane_distance_to,
        "utils.lmap": utils.lmap,
    }


_source_problems: list[str] | None = None


def source_problems() -> list[str]:
    """The reproduced highway-env functions whose source differs from 1.12.1's (checked once per process).

    A non-empty list makes every :class:`KinematicsObserver` use highway-env's own code, after one warning.
    """
    global _source_problems
    if _source_problems is None:
        problems = stock_source_problems(_reproduced(), _STOCK_DIGESTS)
        _source_problems = problems
        if problems:
            warnings.warn(
                "ind_sb3.envs.observation uses highway-env's own Kinematics observation (same values, stock speed): "
                + "; ".join(problems),
                RuntimeWarning,
                stacklevel=3,
            )
    return _source_problems


def _kind_of(cls: type) -> int:
    """Classify a road entity class by which ``to_dict`` it uses.

    :param cls: class of a vehicle or road object
    :return: ``_KIND_VEHICLE`` for the unmodified ``Vehicle.to_dict``/``velocity``/``direction``,
        ``_KIND_OBJECT`` for the unmodified ``RoadObject.to_dict``, ``_KIND_UNSUPPORTED`` otherwise
    """
    kind = _kind_cache.get(cls)
    if kind is None:
        to_dict = getattr(cls, "to_dict", None)
        if (
            to_dict is Vehicle.to_dict
            and getattr(cls, "velocity", None) is Vehicle.velocity
            and getattr(cls, "direction", None) is RoadObject.direction
        ):
            kind = _KIND_VEHICLE
        elif to_dict is RoadObject.to_dict:
            kind = _KIND_OBJECT
        else:
            kind = _KIND_UNSUPPORTED
        _kind_cache[cls] = kind
    return kind


class _Gathered:
    """State of the observers and of the road entities they may perceive, as float64 arrays.

    :param entities: ``road.vehicles`` followed (if obstacles are included) by ``road.objects``
    :param n_vehicles: how many of ``entities`` come from ``road.vehicles``
    :param positions: ``(N, 2)`` positions
    :param headings: ``(N,)`` headings
    :param speeds: ``(N,)`` speeds, 0 for road objects (unused by their ``to_dict``)
    :param is_object: ``(N,)`` True where ``RoadObject.to_dict`` applies
    """

    __slots__ = ("entities", "headings", "is_object", "n_vehicles", "positions", "speeds")

    def __init__(
        self,
        entities: list[Any],
        n_vehicles: int,
        positions: np.ndarray,
        headings: np.ndarray,
        speeds: np.ndarray,
        is_object: np.ndarray,
    ) -> None:
        self.entities = entities
        self.n_vehicles = n_vehicles
        self.positions = positions
        self.headings = headings
        self.speeds = speeds
        self.is_object = is_object


def _gather(entities: list[Any], n_vehicles: int) -> _Gathered | None:
    """Collect the state arrays of road entities.

    :param entities: vehicles then road objects
    :param n_vehicles: number of leading entries that are road vehicles
    :return: the gathered arrays, or None when some entity needs the stock code path
    """
    n = len(entities)
    kinds = [_kind_of(type(e)) for e in entities]
    if _KIND_UNSUPPORTED in kinds:
        return None
    positions_list = [e.position for e in entities]
    headings_list = [e.heading for e in entities]
    # Float32 positions or headings would make the stock arithmetic run (partly) in float32.
    if any(getattr(p, "dtype", None) != _FLOAT64 or np.shape(p) != (2,) for p in positions_list):
        return None
    if not {type(h) for h in headings_list} <= _HEADING_TYPES:
        return None
    is_object = np.fromiter((k == _KIND_OBJECT for k in kinds), dtype=bool, count=n)
    speeds = np.fromiter(
        (0.0 if k == _KIND_OBJECT else e.speed for e, k in zip(entities, kinds, strict=True)),
        dtype=np.float64,
        count=n,
    )
    positions = np.array(positions_list, dtype=np.float64).reshape(n, 2)
    headings = np.array(headings_list, dtype=np.float64).reshape(n)
    return _Gathered(entities, n_vehicles, positions, headings, speeds, is_object)


class KinematicsObserver:
    """Observes one or several controlled vehicles like highway-env's KinematicObservation.

    ``observe(vehicles)`` returns, bit for bit, what one ``KinematicObservation(env, **observation_config)``
    per vehicle, with that vehicle as ``observer_vehicle``, would return; this includes the consumption of
    ``env.np_random`` by ``order="shuffled"`` and the lazy default ``features_range`` that each stock
    instance computes from its observer's road at its first observation of the episode.

    :param env: the highway-env environment (wrappers are unwrapped)
    :param observation_config: per-agent ``Kinematics`` observation config as highway-env takes it; keys
        that ``KinematicObservation`` does not know are ignored like highway-env does
    """

    def __init__(self, env: AbstractEnv, observation_config: dict[str, Any]) -> None:
        self.env: AbstractEnv = getattr(env, "unwrapped", env)
        self.observation_config: dict[str, Any] = dict(observation_config)
        cfg = self.observation_config
        self.features: list[str] = list(cfg.get("features") or KinematicObservation.FEATURES)
        self.vehicles_count: int = cfg.get("vehicles_count", 5)
        self.features_range: dict[str, list[float]] | None = cfg.get("features_range")
        self.absolute: bool = cfg.get("absolute", False)
        self.order: str = cfg.get("order", "sorted")
        self.normalize: bool = cfg.get("normalize", True)
        self.clip: bool = cfg.get("clip", True)
        self.see_behind: bool = cfg.get("see_behind", False)
        self.observe_intentions: bool = cfg.get("observe_intentions", False)
        self.include_obstacles: bool = cfg.get("include_obstacles", True)

        self._column: dict[str, int] = {f: j for j, f in enumerate(self.features)}
        #: Unknown or duplicated features (or a non-list, which pandas reads as one column key) are left
        #: to the stock code, which raises or handles them.
        self._stock_only: bool = (
            not isinstance(cfg.get("features") or [], list)
            or len(self._column) != len(self.features)
            or not set(self.features) <= set(KINEMATICS_FEATURES)
            or bool(source_problems())
        )
        self._relative_columns: np.ndarray = np.array(
            [j for j, f in enumerate(self.features) if f in _RELATIVE_KEYS], dtype=np.intp
        )
        self._property_features: list[str] = [f for f in self.features if f in _PROPERTY_KEYS]
        #: Lazily computed default ``features_range`` per observer index, for the current episode.
        self._ranges: dict[int, dict[str, list[float]]] = {}
        #: Normalisation parameters derived from ``_ranges``, same keys.
        self._range_params: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        #: Stock observation instances for the fallback path, per observer index, for the current episode.
        self._stock: dict[int, KinematicObservation] = {}

    def space(self) -> spaces.Box:
        """Observation space of one observer, same as ``KinematicObservation.space()``.

        :return: an unbounded float32 box of shape ``(vehicles_count, len(features))``
        """
        return spaces.Box(shape=(self.vehicles_count, len(self.features)), low=-np.inf, high=np.inf, dtype=np.float32)

    def reset(self) -> None:
        """Forget per-episode state; call at every env reset.

        highway-env re-creates its observation types at every reset, which drops their lazily computed
        ``features_range``, so the cache kept here has to go too.
        """
        self._ranges.clear()
        self._range_params.clear()
        self._stock.clear()

    def observe(self, vehicles: Sequence[Vehicle]) -> list[np.ndarray]:
        """Observe the scene from each given vehicle.

        :param vehicles: observer vehicles; the position in this sequence identifies the observer for the
            per-episode ``features_range`` cache
        :return: one float32 observation per observer, in order
        """
        env = self.env
        if not env.road:
            return [np.zeros(self.space().shape) for _ in vehicles]
        if not vehicles:
            return []
        if self._stock_only:
            return self._observe_stock(vehicles)
        road = env.road
        entities = list(road.vehicles)
        n_vehicles = len(entities)
        if self.include_obstacles:
            entities.extend(road.objects)
        state = _gather(entities, n_vehicles)
        observers = _gather(list(vehicles), len(vehicles))
        if state is None or observers is None or observers.is_object.any():
            return self._observe_stock(vehicles)

        selections = self._select(state, observers, vehicles)
        base = self._entity_features(state, selections)
        ego = self._ego_features(observers, vehicles)
        custom_params = (
            self._normalisation_params(self.features_range) if self.normalize and self.features_range else None
        )

        results: list[np.ndarray] = []
        n_features = len(self.features)
        for m, selected in enumerate(selections):
            n_rows = 1 + len(selected)
            obs = np.zeros((max(n_rows, self.vehicles_count), n_features))
            obs[0] = ego[m]
            if len(selected):
                block = base[selected]
                if not self.absolute and len(self._relative_columns):
                    rel = self._relative_columns
                    block[:, rel] = block[:, rel] - ego[m, rel]
                obs[1:n_rows] = block
            if self.normalize:
                columns, low, span = custom_params or self._default_params(m, vehicles[m])
                if len(columns):
                    # Same operation order as utils.lmap(v, [low, high], [-1, 1]); padding rows stay 0.
                    scaled = -1 + (obs[:n_rows, columns] - low) * 2 / span
                    if self.clip:
                        scaled = np.clip(scaled, -1, 1)
                    obs[:n_rows, columns] = scaled
            if self.order == "shuffled":
                env.np_random.shuffle(obs[1:])
            results.append(obs.astype(np.float32))
        return results

    # ------------------------------------------------------------------------------------------------------
    # Perception: which entities each observer sees, in which order (Road.close_objects_to)
    # ------------------------------------------------------------------------------------------------------

    def _select(self, state: _Gathered, observers: _Gathered, vehicles: Sequence[Vehicle]) -> list[np.ndarray]:
        """Indices into ``state.entities`` of the observed entities of each observer, in observation order.

        :param state: gathered road entities
        :param observers: gathered observers
        :param vehicles: the observer vehicles
        :return: one index array per observer
        """
        distance = self.env.PERCEPTION_DISTANCE
        n = len(state.entities)
        # (M, N, 2) differences, exactly ``v.position - vehicle.position``.
        delta = state.positions[None, :, :] - observers.positions[:, None, :]
        dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
        in_range = dist < distance
        near = np.abs(dist - distance) <= _REL_TOL * abs(distance)
        if near.any():
            for m, j in zip(*np.nonzero(near), strict=True):
                in_range[m, j] = np.linalg.norm(state.entities[j].position - vehicles[m].position) < distance

        sort = self.order == "sorted"
        count = self.vehicles_count - 1
        n_veh = state.n_vehicles
        selections: list[np.ndarray] = []
        for m, observer in enumerate(vehicles):
            candidates = in_range[m].copy()
            for j in range(n_veh):
                if state.entities[j] is observer:
                    candidates[j] = False
            # Vehicles need sort keys for see_behind and sorting; obstacles are always filtered on them.
            need_key = np.zeros(n, dtype=bool)
            if sort or not self.see_behind:
                need_key[:n_veh] = candidates[:n_veh]
            need_key[n_veh:] = candidates[n_veh:]
            keys = np.zeros(n)
            exact = np.zeros(n, dtype=bool)
            tol = np.zeros(n)
            if need_key.any():
                lane = observer.lane
                if type(lane) is StraightLane and (type(observer).lane_distance_to is RoadObject.lane_distance_to):
                    origin_long = lane.local_coordinates(observer.position)[0]
                    rel_start = state.positions - lane.start
                    direction = lane.direction
                    keys = rel_start[:, 0] * direction[0] + rel_start[:, 1] * direction[1] - origin_long
                    tol = _REL_TOL * (np.abs(rel_start).sum(axis=1) + abs(origin_long) + 1.0)
                else:
                    for j in np.flatnonzero(need_key):
                        keys[j] = observer.lane_distance_to(state.entities[j])
                    exact = need_key.copy()

                threshold = -2 * observer.LENGTH
                filtered = need_key.copy()
                if self.see_behind:
                    filtered[:n_veh] = False
                close = filtered & ~exact & (np.abs(keys - threshold) <= tol)
                for j in np.flatnonzero(close):
                    keys[j] = observer.lane_distance_to(state.entities[j])
                    exact[j] = True
                candidates &= ~filtered | (threshold < keys)

            selected = np.flatnonzero(candidates)
            if sort and len(selected) > 1:
                selected = self._sorted(selected, keys, exact, tol, observer, state)
            if count:
                selected = selected[:count]
            selections.append(selected[-self.vehicles_count + 1 :])
        return selections

    @staticmethod
    def _sorted(
        selected: np.ndarray,
        keys: np.ndarray,
        exact: np.ndarray,
        tol: np.ndarray,
        observer: Vehicle,
        state: _Gathered,
    ) -> np.ndarray:
        """Stable sort by ``abs(lane_distance_to)``, exact even for (near-)ties.

        :param selected: candidate indices in road order
        :param keys: signed lane distances (vectorised unless ``exact``)
        :param exact: where ``keys`` holds the stock scalar value
        :param tol: bound on the error of vectorised keys
        :param observer: the observer vehicle
        :param state: gathered road entities
        :return: ``selected`` reordered
        """
        abs_keys = np.abs(keys[selected])
        order = np.argsort(abs_keys, kind="stable")
        if not exact[selected].all():
            sorted_keys = abs_keys[order]
            sorted_tol = np.where(exact[selected], 0.0, tol[selected])[order]
            if (np.diff(sorted_keys) <= sorted_tol[1:] + sorted_tol[:-1]).any():
                # Two keys are too close to trust the vectorised arithmetic: use the stock values.
                abs_keys = np.array(
                    [abs(observer.lane_distance_to(state.entities[j])) for j in selected], dtype=np.float64
                )
                order = np.argsort(abs_keys, kind="stable")
        return selected[order]

    # ------------------------------------------------------------------------------------------------------
    # Features (Vehicle.to_dict / RoadObject.to_dict)
    # ------------------------------------------------------------------------------------------------------

    def _vector_features(self, state: _Gathered) -> np.ndarray:
        """Absolute ``to_dict`` values of the features that only need positions, headings and speeds.

        :param state: gathered vehicles or objects
        :return: ``(N, F)`` float64 array; per-vehicle property columns are left uninitialised
        """
        base = np.empty((len(state.entities), len(self.features)))
        is_object = state.is_object
        has_objects = bool(is_object.any())
        cos_h: np.ndarray | None = None
        sin_h: np.ndarray | None = None
        for j, feature in enumerate(self.features):
            if feature == "presence":
                base[:, j] = 1.0
            elif feature == "x":
                base[:, j] = state.positions[:, 0]
            elif feature == "y":
                base[:, j] = state.positions[:, 1]
            elif feature in ("vx", "cos_h"):
                if cos_h is None:
                    cos_h = np.cos(state.headings)
                # Vehicle.velocity is speed * [cos(heading), sin(heading)].
                base[:, j] = state.speeds * cos_h if feature == "vx" else cos_h
            elif feature in ("vy", "sin_h"):
                if sin_h is None:
                    sin_h = np.sin(state.headings)
                base[:, j] = state.speeds * sin_h if feature == "vy" else sin_h
            elif feature == "heading":
                base[:, j] = state.headings
                if has_objects:
                    # RoadObject.to_dict has no "heading" key: pandas.concat fills in NaN.
                    base[is_object, j] = np.nan
            if has_objects and feature in ("vx", "vy"):
                # RoadObject.to_dict reports 0.0 whatever the speed (and 0 * cos could give -0.0).
                base[is_object, j] = 0.0
        return base

    def _entity_features(self, state: _Gathered, selections: list[np.ndarray]) -> np.ndarray:
        """Absolute ``to_dict(observe_intentions=...)`` values of the road entities.

        :param state: gathered road entities
        :param selections: observed entities per observer; per-vehicle properties are read only for these
        :return: ``(N, F)`` float64 array (rows of unobserved entities may be partly uninitialised)
        """
        base = self._vector_features(state)
        if self._property_features and selections:
            for i in np.unique(np.concatenate(selections)):
                values = self._property_values(state.entities[i], bool(state.is_object[i]), self.observe_intentions)
                for feature in self._property_features:
                    base[i, self._column[feature]] = values[feature]
        return base

    def _ego_features(self, observers: _Gathered, vehicles: Sequence[Vehicle]) -> np.ndarray:
        """``observer.to_dict()`` values of each observer: absolute, with intentions always on.

        :param observers: gathered observers
        :param vehicles: the observer vehicles
        :return: ``(M, F)`` float64 array
        """
        ego = self._vector_features(observers)
        if self._property_features:
            for m, vehicle in enumerate(vehicles):
                values = self._property_values(vehicle, False, True)
                for feature in self._property_features:
                    ego[m, self._column[feature]] = values[feature]
        return ego

    @staticmethod
    def _property_values(entity: Any, is_object: bool, observe_intentions: bool) -> dict[str, float]:
        """Feature values that come from per-vehicle properties in ``to_dict``.

        :param entity: a vehicle or road object
        :param is_object: whether ``RoadObject.to_dict`` applies (no lane offsets, no intentions)
        :param observe_intentions: whether ``cos_d``/``sin_d`` are reported for vehicles
        :return: values of cos_d, sin_d, long_off, lat_off, ang_off (NaN where ``to_dict`` has no key)
        """
        if is_object:
            return {"cos_d": 0.0, "sin_d": 0.0, "long_off": np.nan, "lat_off": np.nan, "ang_off": np.nan}
        if observe_intentions:
            destination = entity.destination_direction
            cos_d, sin_d = destination[0], destination[1]
        else:
            cos_d = sin_d = 0.0
        offset = entity.lane_offset
        return {
            "cos_d": cos_d,
            "sin_d": sin_d,
            "long_off": offset[0],
            "lat_off": offset[1],
            "ang_off": offset[2],
        }

    # ------------------------------------------------------------------------------------------------------
    # Normalisation
    # ------------------------------------------------------------------------------------------------------

    def _normalisation_params(
        self, features_range: dict[str, list[float]]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Columns, lower bounds and widths of the normalised features.

        :param features_range: mapping from feature name to ``[low, high]``
        :return: column indices, ``low`` and ``high - low`` (computed with the original scalars) as arrays
        """
        columns: list[int] = []
        lows: list[float] = []
        spans: list[float] = []
        for feature, f_range in features_range.items():
            j = self._column.get(feature)
            if j is not None:
                columns.append(j)
                lows.append(f_range[0])
                spans.append(f_range[1] - f_range[0])
        return (
            np.array(columns, dtype=np.intp),
            np.array(lows, dtype=np.float64),
            np.array(spans, dtype=np.float64),
        )

    def _default_params(self, index: int, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Normalisation parameters from the lazily computed default ``features_range`` of one observer.

        :param index: observer index
        :param vehicle: the observer, whose current lane fixes the lateral range for the whole episode
        :return: see :meth:`_normalisation_params`
        """
        params = self._range_params.get(index)
        if params is None:
            params = self._normalisation_params(self._default_range(index, vehicle))
            self._range_params[index] = params
        return params

    def _default_range(self, index: int, vehicle: Vehicle) -> dict[str, list[float]]:
        """The default ``features_range`` of ``KinematicObservation.normalize_obs``, cached per episode.

        :param index: observer index
        :param vehicle: the observer vehicle
        :return: the range dict
        """
        features_range = self._ranges.get(index)
        if features_range is None:
            side_lanes = self.env.road.network.all_side_lanes(vehicle.lane_index)
            features_range = {
                "x": [-5.0 * Vehicle.MAX_SPEED, 5.0 * Vehicle.MAX_SPEED],
                "y": [
                    -AbstractLane.DEFAULT_WIDTH * len(side_lanes),
                    AbstractLane.DEFAULT_WIDTH * len(side_lanes),
                ],
                "vx": [-2 * Vehicle.MAX_SPEED, 2 * Vehicle.MAX_SPEED],
                "vy": [-2 * Vehicle.MAX_SPEED, 2 * Vehicle.MAX_SPEED],
            }
            self._ranges[index] = features_range
        return features_range

    # ------------------------------------------------------------------------------------------------------
    # Stock fallback
    # ------------------------------------------------------------------------------------------------------

    def _observe_stock(self, vehicles: Sequence[Vehicle]) -> list[np.ndarray]:
        """Observe with highway-env's own ``KinematicObservation``, sharing the per-episode range cache.

        :param vehicles: observer vehicles
        :return: one observation per observer
        """
        results: list[np.ndarray] = []
        for m, vehicle in enumerate(vehicles):
            stock = self._stock.get(m)
            if stock is None:
                stock = KinematicObservation(self.env, **self.observation_config)
                self._stock[m] = stock
            stock.observer_vehicle = vehicle
            lazy_range = not self.features_range
            if lazy_range and m in self._ranges:
                stock.features_range = self._ranges[m]
            results.append(stock.observe())
            if lazy_range and stock.features_range and m not in self._ranges:
                self._ranges[m] = stock.features_range
        return results
