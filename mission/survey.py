"""Survey planning: a lawnmower over a polygon at constant depth, with turns this vehicle can fly (pure).

The vehicle turns no tighter than its reference can: radius ``R = speed / r_max`` (guidance
``r_max_radps``, GUI_R_MAX: 0.12 rad/s, 12.5 m at 1.5 m/s). After a turn of ``delta`` at a waypoint
it needs a length of the next leg to turn onto it and settle, modelled as

    turn_in_length(delta) = R sin(delta) + K R (1 - cos(delta))

(the along-leg distance of the turn, plus a convergence of K turn radii per radius of overshoot off
the new line); K = 3 is calibrated on the measurement of the control core's note: legs after a
90 degree turn need about 50 m to settle (12.5 + 3 x 12.5 = 50 m). Its largest value, ``6.16 R`` at
about 162 degrees (77 m at 1.5 m/s), is the lead-in of every survey line.

The pattern: lines along ``heading`` (default: the polygon's longest edge), ``spacing`` apart, the
first and last half a spacing inside the polygon (a swath of ``spacing`` covers it to its edges).
Each line is flown in alternate directions as four waypoints:

1. the *turn-in* point, ``lead_in`` before the polygon on the line's extension: any turn onto the
   line (from the previous line's run-out, from the start, from a repeat's jump) ends on the line
   before the survey part starts;
2. the line's start on the polygon edge, and 3. its end on the far edge: the survey leg (2 -> 3);
4. the *run-out* point, ``R`` beyond the edge: guidance switches legs inside the acceptance radius,
   so the line is held past the edge before the turn begins.

The points shaping each turn carry their own acceptance radius (param2, :func:`turn_point_acceptance_m`).

From one line's run-out to the next line's turn-in is a gentle diagonal transit (about 20 degrees
off the line), then the large turn onto the next line inside its lead-in. ``repeat = N`` appends a
``DO_JUMP`` back to the first turn-in with repeat count N - 1 (the pattern is flown N times). A
speed, when given, is a ``DO_CHANGE_SPEED`` first. :func:`turn_warnings` is what ``auv-mission
validate`` says about legs too short to turn into.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from mission import model as mm

Point = tuple[float, float]

#: Settling distance per turn radius of overshoot (see the module docstring).
SETTLE_RADII = 3.0
#: The guidance defaults (autopilot.core.guidance.GuidanceSettings / the shipped config).
CRUISE_SPEED_MPS = 1.5
R_MAX_RADPS = 0.12
CMD_DO_JUMP = mm.CMD_DO_JUMP


def min_turn_radius_m(speed_mps: float, r_max_radps: float = R_MAX_RADPS) -> float:
    """The tightest turn of the vehicle's reference at ``speed_mps`` [m]."""
    return speed_mps / r_max_radps


def turn_in_length_m(delta_rad: float, radius_m: float) -> float:
    """Length of the next leg needed to turn by ``delta_rad`` onto it and settle on it [m]."""
    d = min(abs(delta_rad), math.pi)
    return radius_m * math.sin(d) + SETTLE_RADII * radius_m * (1.0 - math.cos(d))


def max_turn_in_length_m(radius_m: float) -> float:
    """The largest :func:`turn_in_length_m` over all turns (about 6.16 R)."""
    d = math.pi - math.atan(1.0 / SETTLE_RADII)  # where its derivative is zero
    return turn_in_length_m(d, radius_m)


@dataclass(frozen=True)
class SurveyPlan:
    mission: mm.Mission
    lines: tuple[tuple[Point, Point], ...]  #: survey legs (polygon edge to edge, north/east m), flown order
    survey_legs: tuple[tuple[int, int], ...]  #: (seq of the line's start item, seq of its end item)
    turn_radius_m: float
    lead_in_m: float  #: straight extension of each line beyond the polygon, both ends [m]
    approach_m: float  #: the first line's lead-in (the vehicle comes from anywhere) [m]
    order: tuple[int, ...]  #: the lines (0 = least across) in the order flown
    length_m: float  #: the whole path from the first point, repeats included [m]
    polygon: tuple[Point, ...] = ()  #: the operator's polygon (north, east m), as given


def plan_survey(polygon: Sequence[Point], spacing_m: float, depth_m: float, heading_deg: float | None = None,
                speed_mps: float | None = None, repeat: int = 1, turn_radius_m: float | None = None) -> SurveyPlan:
    """The lawnmower over ``polygon`` (north, east metres from the origin); ValueError for bad input."""
    poly = [(float(n), float(e)) for n, e in polygon]
    _check(poly, spacing_m, depth_m, speed_mps, repeat, turn_radius_m)
    speed = speed_mps or CRUISE_SPEED_MPS
    radius = turn_radius_m if turn_radius_m is not None else min_turn_radius_m(speed)
    ext, approach = turn_in_length_m(math.pi / 2, radius), 2.0 * max_turn_in_length_m(radius)
    h = math.radians(heading_deg) if heading_deg is not None else _longest_edge_heading(poly)
    u, v = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))  # along, across (north, east)
    lines = _lines(poly, u, v, spacing_m)
    if not lines:
        raise ValueError("the polygon has no extent across the lines")
    arc_radius = turn_circle_radius_m(speed, radius)
    order = line_order(len(lines), spacing_m, arc_radius)
    # (across, start, end, direction) of each line in flight order, directions alternating
    flights = []
    for k, i in enumerate(order):
        c, a0, a1 = lines[i]
        flights.append((c, a0, a1, 1.0) if k % 2 == 0 else (c, a1, a0, -1.0))
    items: list[mm.MissionItem] = [mm.change_speed(speed)] if speed_mps is not None else []
    first = len(items)
    legs, flown = [], []

    def add(a: float, c: float, acceptance_m: float = 0.0) -> None:
        n, e = u[0] * a + v[0] * c, u[1] * a + v[1] * c
        items.append(mm.waypoint(round(n, 2), round(e, 2), depth_m, acceptance_m))  # cm: readable files

    for k, (c, a0, a1, d) in enumerate(flights):
        if k == 0:
            add(a0 - d * approach, c)  # from wherever the vehicle starts: room for any turn
        add(a0, c)
        add(a1, c)
        legs.append((len(items) - 2, len(items) - 1))
        flown.append(tuple((items[j].x, items[j].y) for j in legs[-1]))
        if k + 1 < len(flights):
            nc, na0, _, _ = flights[k + 1]
            outer = d * max(d * (a1 + d * ext), d * (na0 + d * ext))  # both extensions reach it
            add(outer, c)
            for a, cc in _arc((outer, c), (outer, nc), d, arc_radius):
                add(a, cc, turn_point_acceptance_m(radius))
            add(outer, nc)
        else:
            add(a1 + d * radius, c)  # hold the last line past the edge
    if repeat > 1:
        items.append(mm.MissionItem(CMD_DO_JUMP, mm.MAV_FRAME_MISSION, float(first), float(repeat - 1)))
    mission = mm.Mission(tuple(items))
    return SurveyPlan(mission, tuple(flown), tuple(legs), radius, ext, approach, order,
                      _path_length(mission, first, repeat), tuple(poly))


def turn_point_acceptance_m(turn_radius_m: float) -> float:
    """Acceptance radius [m] of the points that shape a turn between lines (their param2): half the
    turn radius. In SIL (issue 12's survey) the vehicle passes 4.1-4.4 m outside them on the half
    circles (measured), so with the default 4 m they were passed, not reached (no
    MISSION_ITEM_REACHED); with R / 2 (6.25 m at 1.5 m/s) every one is reached. The survey legs' own
    points keep the default: that is where the track must be tight."""
    return turn_radius_m / 2.0


def turn_circle_radius_m(speed_mps: float, turn_radius_m: float) -> float:
    """Radius of the turns between lines [m]: twice the tightest turn (the reference keeps half its
    turn rate to correct with), and no less than the guidance's smallest loiter circle at that
    speed for the shipped vehicle (20.6 m at 1.5 m/s: sideslip included)."""
    from autopilot.core.loiter import min_loiter_radius_m
    from autopilot.core.params import VehicleParams

    return max(2.0 * turn_radius_m, min_loiter_radius_m(VehicleParams(), speed_mps, R_MAX_RADPS))


def line_order(n: int, spacing_m: float, arc_radius_m: float) -> tuple[int, ...]:
    """The order the lines are flown in: consecutive lines at least two turn-circle radii apart, so
    lines closer than that are interleaved: with 25 m spacing and 25 m turns, every second line:
    0, 2, 4, 1, 3, 5."""
    skip = max(1, math.ceil(2.0 * arc_radius_m / spacing_m - 1e-9))
    return tuple(i for r in range(skip) for i in range(r, n, skip))


def _arc(p: Point, q: Point, d: float, min_radius_m: float) -> list[Point]:
    """Interior points, at most 30 degrees of turn apart, of a turn from ``p`` (flying towards ``d``
    along) to ``q`` (flying back), both at the same along coordinate: a half circle when they are at
    least two ``min_radius_m`` apart; closer, an omega (Dubins-like: a turn away on a circle of
    ``min_radius_m``, the far side of a circle of the same radius, a turn back), tangent all through."""
    gap = abs(q[1] - p[1])
    side = 1.0 if q[1] >= p[1] else -1.0
    r = min_radius_m
    if gap >= 2.0 * r:
        local = _arc_points((0.0, gap / 2), gap / 2, -90.0, 180.0)
    else:  # local frame: p at (0, 0) heading +x, q at (0, gap) heading -x
        h = math.sqrt(4.0 * r * r - (gap / 2 + r) ** 2)
        t = math.degrees(math.atan2(gap / 2 + r, h))  # tangency direction from the first circle's centre
        local = (_arc_points((0.0, -r), r, 90.0, -(90.0 - t))
                 + _arc_points((h, gap / 2), r, t + 180.0, 360.0 - 2.0 * t)[1:]
                 + _arc_points((0.0, gap + r), r, -t, -(90.0 - t))[1:])
    return [(p[0] + d * x, p[1] + side * y) for x, y in local[1:-1]]


def _arc_points(centre: Point, radius: float, start_deg: float, sweep_deg: float) -> list[Point]:
    """Points on a circle from ``start_deg`` through ``sweep_deg`` (signed), both ends included."""
    k = max(1, math.ceil(abs(sweep_deg) / 30.0 - 1e-9))
    angles = [math.radians(start_deg + sweep_deg * j / k) for j in range(k + 1)]
    return [(centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a)) for a in angles]


def _check(poly, spacing_m, depth_m, speed_mps, repeat, turn_radius_m) -> None:
    if len(poly) < 3:
        raise ValueError("--polygon needs at least 3 vertices")
    if not all(math.isfinite(x) for p in poly for x in p):
        raise ValueError("--polygon: vertices must be finite")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError("--spacing must be > 0 m")
    if not (math.isfinite(depth_m) and depth_m >= 0):
        raise ValueError("--depth must be >= 0 m")
    if speed_mps is not None and not (math.isfinite(speed_mps) and speed_mps > 0):
        raise ValueError("--speed must be > 0 m/s")
    if repeat < 1:
        raise ValueError("--repeat must be >= 1")
    if turn_radius_m is not None and not (math.isfinite(turn_radius_m) and turn_radius_m > 0):
        raise ValueError("--turn-radius must be > 0 m")


def _longest_edge_heading(poly: Sequence[Point]) -> float:
    a, b = max(zip(poly, poly[1:] + poly[:1]), key=lambda ab: math.dist(*ab))
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _lines(poly: Sequence[Point], u: Point, v: Point, spacing: float) -> list[tuple[float, float, float]]:
    """(across offset, along start, along end) of each line, across ascending; a line spans the
    polygon's extent along it (a non-convex polygon's gaps are crossed, not flown around)."""
    uv = [(p[0] * u[0] + p[1] * u[1], p[0] * v[0] + p[1] * v[1]) for p in poly]
    c_lo, c_hi = min(c for _, c in uv), max(c for _, c in uv)
    width = c_hi - c_lo
    n = max(1, math.ceil(width / spacing - 1e-9))
    c0 = c_lo + (width - (n - 1) * spacing) / 2.0
    out = []
    for k in range(n):
        c = c0 + k * spacing
        hits = []
        for (a1, c1), (a2, c2) in zip(uv, uv[1:] + uv[:1]):
            if (c1 - c) * (c2 - c) <= 0 and c1 != c2:
                hits.append(a1 + (c - c1) * (a2 - a1) / (c2 - c1))
        if len(hits) >= 2 and max(hits) - min(hits) > 1e-6:
            out.append((c, min(hits), max(hits)))
    return out


def _path_length(mission: mm.Mission, first: int, repeat: int) -> float:
    pts = [(it.x, it.y, it.z) for it in mission.items if it.command == mm.CMD_NAV_WAYPOINT]
    one = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
    back = math.dist(pts[-1], pts[0]) if pts else 0.0
    return repeat * one + (repeat - 1) * back


def fence_around(plan: SurveyPlan, margin_m: float) -> mm.Mission:
    """An inclusion fence: the rectangle (along the lines) that holds every waypoint, ``margin_m`` wider
    on each side (the turns swing outside the waypoints by up to a turn radius)."""
    if not (math.isfinite(margin_m) and margin_m >= 0):
        raise ValueError("--fence-margin must be >= 0 m")
    (n0, e0), (n1, e1) = plan.lines[0]
    h = math.atan2(e1 - e0, n1 - n0)
    u, v = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))
    pts = [(it.x, it.y) for it in plan.mission.items if it.command == mm.CMD_NAV_WAYPOINT]
    a = [p[0] * u[0] + p[1] * u[1] for p in pts]
    c = [p[0] * v[0] + p[1] * v[1] for p in pts]
    lo_a, hi_a, lo_c, hi_c = min(a) - margin_m, max(a) + margin_m, min(c) - margin_m, max(c) + margin_m
    corners = [(lo_a, lo_c), (hi_a, lo_c), (hi_a, hi_c), (lo_a, hi_c)]
    ne = [(u[0] * aa + v[0] * cc, u[1] * aa + v[1] * cc) for aa, cc in corners]
    return mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.MAV_FRAME_LOCAL_NED,
                                         4.0, 0.0, 0.0, 0.0, n, e, 0.0) for n, e in ne], mm.MISSION_TYPE_FENCE)


def turn_warnings(mission: mm.Mission, origin: mm.Origin, r_max_radps: float = R_MAX_RADPS,
                  cruise_speed_mps: float = CRUISE_SPEED_MPS) -> list[str]:
    """One line for each leg shorter than the vehicle needs to turn into it and settle (the turn at
    the previous waypoint, at the speed then commanded). The first leg is not judged: where the
    vehicle starts from is not in the mission."""
    out = []
    speed = cruise_speed_mps
    prev: list[tuple[int, float, float, float]] = []  # (seq, north, east, speed) of the last two points
    for seq, it in enumerate(mission.items):
        if it.command == mm.CMD_DO_CHANGE_SPEED and math.isfinite(it.param2):
            speed = cruise_speed_mps if it.param2 == -2.0 else (it.param2 if it.param2 > 0 else speed)
            continue
        if it.command != mm.CMD_NAV_WAYPOINT:
            continue
        n, e = mm.item_ne(it, origin)
        if len(prev) == 2:
            (_, n0, e0, _), (s1, n1, e1, _) = prev
            leg = math.hypot(n - n1, e - e1)
            delta = _turn(n1 - n0, e1 - e0, n - n1, e - e1)
            radius = min_turn_radius_m(speed, r_max_radps)
            need = turn_in_length_m(delta, radius)
            if leg > 1e-6 and leg < need:
                out.append(f"item {seq}: leg of {leg:.0f} m after a {math.degrees(delta):.0f} degree turn at item "
                           f"{s1}: the vehicle needs about {need:.0f} m to turn into it and settle "
                           f"(turn radius {radius:.1f} m)")
        if not prev or math.hypot(n - prev[-1][1], e - prev[-1][2]) > 1e-6:
            prev = (prev + [(seq, n, e, speed)])[-2:]
    return out


def _turn(n0: float, e0: float, n1: float, e1: float) -> float:
    """Heading change between two leg directions [rad], in [0, pi]."""
    if math.hypot(n0, e0) < 1e-9 or math.hypot(n1, e1) < 1e-9:
        return 0.0
    d = math.atan2(e1, n1) - math.atan2(e0, n0)
    return abs((d + math.pi) % (2 * math.pi) - math.pi)
