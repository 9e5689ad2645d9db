"""Cross-track error along a survey's legs, from a flown track (for the SIL's summary.json). Pure.

A *survey leg* is a leg between two consecutive waypoints of the list that continues the line of the
leg before it and is continued by the leg after it: the part of a straight line the vehicle flies
once it has settled on it. A lawnmower from ``auv-mission survey`` flies each line as turn-in ->
start -> end -> run-out, all on one line, so its survey legs are exactly the start -> end legs over
the polygon, and the turns and the diagonal transits between lines are not counted.

The track is followed leg by leg, in the list's order (a repeat by DO_JUMP starts the order over):
a leg begins when the vehicle comes within ``capture_m`` (the acceptance radius) of its start and
ends when the vehicle passes the plane through its end; the samples in between, over the leg's
span, count, with their horizontal distance from the leg's line as the cross-track error. The
approach to the first line and the turns and transits between lines are not counted.
"""

from __future__ import annotations

import math
from typing import Sequence

from mission import model as mm

Point = tuple[float, float]
#: Two legs are on one line when their directions differ by less than this [rad] ...
COLLINEAR_ANGLE_RAD = math.radians(1.0)
#: ... and the second starts within this of the first's line [m].
COLLINEAR_OFFSET_M = 0.5


def survey_legs(mission: mm.Mission, origin: mm.Origin) -> list[tuple[Point, Point]]:
    """The survey legs (north, east) of ``mission``, in list order (jumps not followed)."""
    pts = [mm.item_ne(it, origin) for it in mission.items if it.command == mm.CMD_NAV_WAYPOINT]
    legs = [(a, b) for a, b in zip(pts, pts[1:]) if math.dist(a, b) > 1e-6]
    return [legs[i] for i in range(1, len(legs) - 1)
            if _collinear(legs[i - 1], legs[i]) and _collinear(legs[i], legs[i + 1])]


def _collinear(l1: tuple[Point, Point], l2: tuple[Point, Point]) -> bool:
    (a, b), (c, d) = l1, l2
    h1 = math.atan2(b[1] - a[1], b[0] - a[0])
    h2 = math.atan2(d[1] - c[1], d[0] - c[0])
    dh = abs((h2 - h1 + math.pi) % (2 * math.pi) - math.pi)
    return dh < COLLINEAR_ANGLE_RAD and abs(_cross(a, b, d)) < COLLINEAR_OFFSET_M


def _cross(a: Point, b: Point, p: Point) -> float:
    """Signed distance of ``p`` from the line a -> b [m] (positive to the right)."""
    dn, de = b[0] - a[0], b[1] - a[1]
    return (-(p[0] - a[0]) * de + (p[1] - a[1]) * dn) / math.hypot(dn, de)


def _along(a: Point, b: Point, p: Point) -> float:
    dn, de = b[0] - a[0], b[1] - a[1]
    return ((p[0] - a[0]) * dn + (p[1] - a[1]) * de) / math.hypot(dn, de)


def cross_track_errors(legs: Sequence[tuple[Point, Point]], track: Sequence[Point],
                       capture_m: float = 4.0) -> list[float]:
    """|cross-track| [m] of the track samples flown along the survey legs (module docstring)."""
    out: list[float] = []
    i, active = 0, False
    for p in track:
        a, b = legs[i]
        if not active:
            active = math.dist(p, a) <= capture_m
            if not active:
                continue
        s = _along(a, b, p)
        if s >= math.dist(a, b):
            i, active = (i + 1) % len(legs), False
        elif s >= 0.0:
            out.append(abs(_cross(a, b, p)))
    return out


def survey_summary(mission: mm.Mission, track: Sequence[Sequence[float]],
                   origin: mm.Origin | None = None) -> dict:
    """``survey_cross_track_rms_m``/``_max_m`` and the leg and sample counts; {} without survey legs."""
    legs = survey_legs(mission, origin or mm.Origin())
    if not legs:
        return {}
    errs = cross_track_errors(legs, [(p[0], p[1]) for p in track])
    if not errs:
        return {"survey_legs": len(legs), "survey_samples": 0}
    return {"survey_cross_track_rms_m": math.sqrt(sum(e * e for e in errs) / len(errs)),
            "survey_cross_track_max_m": max(errs), "survey_legs": len(legs), "survey_samples": len(errs)}
