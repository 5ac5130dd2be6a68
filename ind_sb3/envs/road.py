"""Reading the road around a vehicle: its neighbours in a lane, the lanes beside it (the rules, the replays'
traces and the close-call penalty read them)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["lane_neighbours", "side_lane_index"]


def lane_neighbours(
    core: Any, vehicle: Any, lane_index: tuple | None = None
) -> tuple[tuple[Any, float, float] | None, tuple[Any, float, float] | None]:
    """The nearest vehicle or object ahead of ``vehicle`` in a lane and the nearest behind, as ``(it, gap, closing)``.

    The neighbours are highway-env's ``road.neighbour_vehicles`` in ``lane_index`` (default: the vehicle's own
    lane; another lane, such as :func:`side_lane_index`'s, measures what is beside it there). ``gap`` is bumper
    to bumper along that lane [m] (0 when they overlap); ``closing`` is how fast the gap shrinks [m/s] (the rear
    one's speed minus the front one's, along the lane at ``vehicle``; negative when it grows). None where there
    is none.
    """
    lane_index = lane_index or vehicle.lane_index
    if not lane_index:
        return None, None
    lane = core.road.network.get_lane(lane_index)
    s_vehicle = lane.local_coordinates(vehicle.position)[0]
    heading = lane.heading_at(s_vehicle)
    direction = np.array([np.cos(heading), np.sin(heading)])
    own_speed = float(np.asarray(vehicle.velocity) @ direction)
    found: list[tuple[Any, float, float] | None] = []
    for other, sign in zip(core.road.neighbour_vehicles(vehicle, lane_index), (1.0, -1.0), strict=True):
        if other is None:
            found.append(None)
            continue
        gap = abs(lane.local_coordinates(other.position)[0] - s_vehicle) - (vehicle.LENGTH + other.LENGTH) / 2
        closing = sign * (own_speed - float(np.asarray(other.velocity) @ direction))
        found.append((other, max(float(gap), 0.0), closing))
    return found[0], found[1]


def side_lane_index(core: Any, vehicle: Any, side: str, lane_index: tuple | None = None) -> tuple | None:
    """The lane beside ``lane_index`` (default: ``vehicle``'s lane): ``side`` ``"left"`` (lane id - 1, highway-env's
    lane 0 is the leftmost) or ``"right"`` (id + 1); None at the road's edge, where ``LANE_LEFT`` / ``LANE_RIGHT``
    keep the lane."""
    lane_index = lane_index or vehicle.lane_index
    if not lane_index:
        return None
    _from, _to, _id = lane_index
    side_id = _id - 1 if side == "left" else _id + 1
    lanes = core.road.network.all_side_lanes(lane_index)
    return (_from, _to, side_id) if 0 <= side_id < len(lanes) else None
