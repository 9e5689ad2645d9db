"""How far a flown track was from its mission's planned path (``plan_deviation_*_m`` of summary.json). Pure.

The planned path is the polyline the planner drew: from where the vehicle started through the
navigation points in the order they are flown (:func:`mission.flight_plan.planned_flight`: a loiter
is its centre, an RTL the origin at the surface, a DO_JUMP goes back to its target). The
deviation of a track sample is its 3-D distance from the nearest point of that polyline, so a
fly-by corner counts with its cut, and a loiter or hold circle with its radius.
"""

from __future__ import annotations

import math
from typing import Sequence

from mission import model as mm
from mission.flight_plan import planned_flight

Point = tuple[float, float, float]


def planned_waypoints(mission: mm.Mission, start: Sequence[float],
                      origin: mm.Origin | None = None) -> list[tuple[float, float, float, float]]:
    """The planned path with each point's acceptance radius (north, east, depth, radius) [m] in the
    order flown (jumps followed); the start has radius 0 (what the plots draw)."""
    return list(planned_flight(mission, start, origin).points)


def planned_path(mission: mm.Mission, start: Sequence[float], origin: mm.Origin | None = None) -> list[Point]:
    """The planned polyline (north, east, depth) [m]: ``start``, then the points in the order flown."""
    return [p[:3] for p in planned_waypoints(mission, start, origin)]


def distance_to_path_m(p: Sequence[float], path: Sequence[Point]) -> float:
    """3-D distance [m] of ``p`` from the nearest point of the polyline ``path``."""
    if len(path) == 1:
        return math.dist(p[:3], path[0])
    return min(_segment_distance(p, a, b) for a, b in zip(path, path[1:]))


def _segment_distance(p: Sequence[float], a: Point, b: Point) -> float:
    ab = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    length_sq = ab[0] ** 2 + ab[1] ** 2 + ab[2] ** 2
    s = 0.0
    if length_sq > 1e-12:
        s = ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1] + (p[2] - a[2]) * ab[2]) / length_sq
        s = min(1.0, max(0.0, s))
    return math.dist(p[:3], (a[0] + s * ab[0], a[1] + s * ab[1], a[2] + s * ab[2]))


def plan_deviation(path: Sequence[Point], track: Sequence[Sequence[float]]) -> dict[str, float | None]:
    """``plan_deviation_max_m`` and ``plan_deviation_rms_m`` of the track samples (None: no samples)."""
    ds = [distance_to_path_m(p, path) for p in track]
    if not ds:
        return {"plan_deviation_max_m": None, "plan_deviation_rms_m": None}
    return {"plan_deviation_max_m": max(ds), "plan_deviation_rms_m": math.sqrt(sum(d * d for d in ds) / len(ds))}
