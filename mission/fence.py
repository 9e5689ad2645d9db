"""The geofence: where the vehicle may be, from the fence mission list (pure, no I/O).

A fence list (``MAV_MISSION_TYPE_FENCE``) holds, in order:

* polygons: ``FENCE_POLYGON_VERTEX_INCLUSION`` (5001) / ``_EXCLUSION`` (5002), one item per vertex,
  each with param1 = the polygon's vertex count (at least 3, all vertices consecutive);
* circles: ``FENCE_CIRCLE_INCLUSION`` (5003) / ``_EXCLUSION`` (5004), param1 = radius [m];
* ``FENCE_RETURN_POINT`` (5000): kept, not used (a breach flies the configured failsafe action).

Positions are local north/east metres from the mission origin (global items are projected on the
origin's tangent plane, as for waypoints). The vehicle must be inside **every** inclusion zone (their
intersection, the stricter reading: with one survey area and one inclusion zone the readings agree)
and outside every exclusion zone. The maximum depth is the vehicle's depth limit (``LIM_DEPTH_MAX``,
the mission limits' ``depth_max_m``): one number the operator already sets per site from the ground
station and that the upload already checks for every item; :class:`Geofence` carries it so that
:meth:`Geofence.breach` answers for depth too (``None``: no depth limit in this fence).

A mission leaves the fence when a navigation point (or a loiter circle) lies outside it, or when a
leg between two consecutive navigation points crosses its boundary: the legs are straight segments
and are checked as segments, not only at their ends (a leg between two corners of a U-shaped area
leaves it). :func:`mission_problems` names the item for each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

from mission import model as mm

Point = tuple[float, float]

CMD_NAV_LOITER_TURNS = mm.CMD_NAV_LOITER_TURNS
CMD_DO_JUMP = mm.CMD_DO_JUMP
LOITER_COMMANDS = tuple(sorted(mm.LOITER_COMMANDS))
#: Commands with a position the vehicle goes to (RTL goes to the origin).
POSITION_COMMANDS = (mm.CMD_NAV_WAYPOINT, *LOITER_COMMANDS)
POLYGON_COMMANDS = (mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
CIRCLE_COMMANDS = (mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, mm.CMD_NAV_FENCE_CIRCLE_EXCLUSION)
#: Loiter radius when a loiter item gives none (guidance.loiter_radius_m of the shipped config) [m].
DEFAULT_LOITER_RADIUS_M = 15.0
_EPS = 1e-9


@dataclass(frozen=True)
class Zone:
    """One fence zone: a polygon (``vertices``, north/east metres) or a circle (``centre``, ``radius_m``).

    ``first_seq``..``last_seq`` are its items in the fence list (to name it to the operator)."""

    inclusion: bool
    first_seq: int
    last_seq: int
    vertices: tuple[Point, ...] = ()
    centre: Point = (0.0, 0.0)
    radius_m: float = 0.0

    @property
    def name(self) -> str:
        kind = "inclusion" if self.inclusion else "exclusion"
        if self.vertices:
            return f"{kind} polygon (fence items {self.first_seq}-{self.last_seq})"
        return f"{kind} circle (fence item {self.first_seq})"

    def contains(self, p: Point) -> bool:
        if self.vertices:
            return _in_polygon(p, self.vertices)
        return math.dist(p, self.centre) <= self.radius_m

    def boundary_distance_m(self, p: Point) -> float:
        """Distance from ``p`` to the zone's boundary [m] (inside or out)."""
        if self.vertices:
            return min(_point_segment_distance(p, a, b) for a, b in _edges(self.vertices))
        return abs(math.dist(p, self.centre) - self.radius_m)

    def crosses(self, a: Point, b: Point) -> bool:
        """The open segment a-b crosses the boundary (both ends on the same side but the segment
        goes out and back: a non-convex polygon, or a chord through an exclusion circle)."""
        if self.vertices:
            return any(_segments_cross(a, b, c, d) for c, d in _edges(self.vertices))
        # a circle is convex: a chord between two inside points stays inside
        return not self.inclusion and _point_segment_distance(self.centre, a, b) < self.radius_m - _EPS


@dataclass(frozen=True)
class Geofence:
    """Inclusion and exclusion zones plus a maximum depth [m] (None: none)."""

    zones: tuple[Zone, ...] = ()
    max_depth_m: float | None = None

    @property
    def empty(self) -> bool:
        return not self.zones and self.max_depth_m is None

    def breach(self, north_m: float, east_m: float, depth_m: float = 0.0, radius_m: float = 0.0) -> str | None:
        """What the point (or the disc of ``radius_m`` about it: a loiter) breaches, or None."""
        if self.max_depth_m is not None and depth_m > self.max_depth_m + 1e-6:
            return f"depth {depth_m:.1f} m below the fence's {self.max_depth_m:g} m"
        p = (north_m, east_m)
        for z in self.zones:
            inside = z.contains(p)
            near = radius_m > 0 and z.boundary_distance_m(p) < radius_m  # a point (every tick) skips this
            if z.inclusion and (not inside or near):
                return f"outside the {z.name}"
            if not z.inclusion and (inside or near):
                return f"inside the {z.name}"
        return None

    def leg_breach(self, a: Sequence[float], b: Sequence[float]) -> str | None:
        """What the straight leg from ``a`` to ``b`` (north, east, depth) breaches, or None. Depth
        varies linearly along a leg, so its ends bound it."""
        for p in (a, b):
            why = self.breach(p[0], p[1], p[2])
            if why is not None:
                return why
        for z in self.zones:
            if z.crosses((a[0], a[1]), (b[0], b[1])):
                return f"{'leaves' if z.inclusion else 'enters'} the {z.name}"
        return None


def from_mission(fence: mm.Mission, origin: mm.Origin, max_depth_m: float | None = None) -> Geofence:
    """The :class:`Geofence` of a fence list; :class:`~mission.model.ValidationError` (INVALID,
    the item named) for a polygon whose vertices are not consecutive or whose count is wrong."""
    zones: list[Zone] = []
    items = fence.items
    seq = 0
    while seq < len(items):
        it = items[seq]
        if it.command in POLYGON_COMMANDS:
            zones.append(_polygon(items, seq, origin))
            seq += int(it.param1)
            continue
        if it.command in CIRCLE_COMMANDS:
            zones.append(Zone(it.command == mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, seq, seq,
                              centre=mm.item_ne(it, origin), radius_m=float(it.param1)))
        seq += 1
    return Geofence(tuple(zones), max_depth_m)


def _polygon(items: Sequence[mm.MissionItem], first: int, origin: mm.Origin) -> Zone:
    head = items[first]
    n = int(head.param1)
    if first + n > len(items):
        raise FenceError(mm.INVALID, f"polygon of {n} vertices, only {len(items) - first} items left", first,
                         f"fence item {first}: {n} vertices, {len(items) - first} left")
    for k in range(first, first + n):
        it = items[k]
        if it.command != head.command or int(it.param1) != n:
            raise FenceError(mm.INVALID, f"vertex {k - first} of the polygon at item {first} "
                             f"(command {it.command}, count {it.param1:g}) breaks it", k,
                             f"fence item {k}: polygon of item {first} broken")
    verts = tuple(mm.item_ne(items[k], origin) for k in range(first, first + n))
    return Zone(head.command == mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, first, first + n - 1, vertices=verts)


# --- the mission against the fence ---------------------------------------------------------------------
@dataclass(frozen=True)
class NavPoint:
    seq: int
    north_m: float
    east_m: float
    depth_m: float
    radius_m: float = 0.0  #: a loiter circle's radius [m] (0: a point)

    @property
    def ned(self) -> tuple[float, float, float]:
        return (self.north_m, self.east_m, self.depth_m)


def nav_points(mission: mm.Mission, origin: mm.Origin, default_loiter_radius_m: float = DEFAULT_LOITER_RADIUS_M,
               rally: mm.Mission | None = None) -> list[NavPoint]:
    """The positions the mission goes to, in order. RTL: as the executor flies it, the rally point
    nearest to where the vehicle is (the previous point), else the origin at the surface."""
    homes = [(*mm.item_ne(it, origin), max(0.0, mm.item_depth(it, origin))) for it in (rally.items if rally else ())]
    out: list[NavPoint] = []
    for seq, it in enumerate(mission.items):
        if it.command in POSITION_COMMANDS:
            n, e = mm.item_ne(it, origin)
            if it.command in LOITER_COMMANDS:
                r = abs(it.param3) if math.isfinite(it.param3) and it.param3 != 0 else default_loiter_radius_m
            else:  # a waypoint passed beside (param3) or held (param1) within its acceptance radius (param2)
                r = max(abs(it.param3) if math.isfinite(it.param3) else 0.0,
                        it.param2 if it.param1 > 0 and math.isfinite(it.param2) else 0.0)
            out.append(NavPoint(seq, n, e, max(0.0, mm.item_depth(it, origin)), r))
        elif it.command == mm.CMD_NAV_RETURN_TO_LAUNCH:
            here = out[-1].ned if out else (0.0, 0.0, 0.0)
            home = min(homes, key=lambda h: math.hypot(h[0] - here[0], h[1] - here[1])) if homes else (0.0, 0.0, 0.0)
            out.append(NavPoint(seq, *home))
    return out


def legs(mission: mm.Mission, points: Sequence[NavPoint]) -> list[tuple[NavPoint, NavPoint]]:
    """Consecutive navigation points, plus the leg each DO_JUMP adds (from the last point before the
    jump to the first point at or after its target). The leg from wherever the vehicle starts is
    not known at upload; the in-flight check covers it."""
    out = list(zip(points, points[1:]))
    for seq, it in enumerate(mission.items):
        if it.command != CMD_DO_JUMP or not math.isfinite(it.param1):
            continue
        before = [p for p in points if p.seq < seq]
        after = [p for p in points if p.seq >= int(it.param1)]
        if before and after and before[-1] is not after[0]:
            out.append((before[-1], after[0]))
    return out


def mission_problems(mission: mm.Mission, fence: Geofence | mm.Mission, origin: mm.Origin,
                     max_depth_m: float | None = None, rally: mm.Mission | None = None) -> list[mm.ValidationError]:
    """Each navigation item of ``mission`` that lies (or whose loiter circle lies) outside the fence
    (INVALID_PARAM5_X) and each leg that leaves it (INVALID, named by the item the leg goes to);
    ``rally``: the rally points an RTL goes to."""
    if isinstance(fence, mm.Mission):
        fence = from_mission(fence, origin, max_depth_m)
    if fence.empty:
        return []
    pts = nav_points(mission, origin, rally=rally)
    out: list[mm.ValidationError] = []
    bad_points = set()
    for p in pts:
        why = fence.breach(p.north_m, p.east_m, p.depth_m, p.radius_m)
        if why is not None:
            bad_points.add(p.seq)
            out.append(FenceError(mm.INVALID_PARAM5_X, f"fence: {why}", p.seq,
                                  f"item {p.seq} outside fence: {_short(why)}"))
    for a, b in legs(mission, pts):
        if a.seq in bad_points or b.seq in bad_points:
            continue  # already named
        why = fence.leg_breach(a.ned, b.ned)
        if why is not None:
            out.append(FenceError(mm.INVALID, f"fence: leg from item {a.seq} {why}", b.seq,
                                  f"item {b.seq} leg leaves fence: {_short(why)}"))
    return sorted(out, key=lambda e: e.seq)


class FenceError(mm.ValidationError):
    """A refusal for the fence; ``short`` is the STATUSTEXT (at most 50 bytes) that names the item."""

    def __init__(self, result: int, message: str, seq: int, short: str):
        super().__init__(result, message, seq)
        self.short = short[:50]


def upload_check(new: mm.Mission, stored: dict[int, mm.Mission], limits: mm.MissionLimits
                 ) -> tuple[mm.ValidationError | None, str | None]:
    """(why the vehicle refuses ``new`` given the lists it ``stored``, or None; a warning to send
    once ``new`` is accepted, or None).

    * a mission that leaves the stored fence is refused (its first such item named);
    * a fence list with a broken polygon is refused;
    * a fence that the stored mission leaves is accepted with a warning: ground stations upload the
      mission first and the fence after it (QGroundControl does), so refusing it would lock an
      operator into the previous site's fence; in flight the fence failsafe still holds.
    """
    try:
        if new.mission_type == mm.MISSION_TYPE_MISSION:
            problems = mission_problems(new, stored.get(mm.MISSION_TYPE_FENCE, mm.Mission()), limits.origin,
                                        rally=stored.get(mm.MISSION_TYPE_RALLY))
            return (problems[0] if problems else None), None
        if new.mission_type == mm.MISSION_TYPE_FENCE:
            problems = mission_problems(stored.get(mm.MISSION_TYPE_MISSION, mm.Mission()), new, limits.origin,
                                        rally=stored.get(mm.MISSION_TYPE_RALLY))
            if problems:
                return None, f"fence: mission item {problems[0].seq} is outside it"[:50]
    except mm.ValidationError as e:  # a broken polygon: in a new fence, refuse it; a stored one was refused
        if new.mission_type == mm.MISSION_TYPE_FENCE:
            return e, None
    return None, None


def _short(why: str) -> str:
    """'outside the inclusion polygon (fence items 0-3)' -> 'incl poly 0-3' (a STATUSTEXT is short)."""
    if why.startswith("depth"):
        return "depth"
    kind = "incl" if "inclusion" in why else "excl"
    shape = "poly" if "polygon" in why else "circle"
    return f"{kind} {shape} {why.rsplit(' ', 1)[-1].rstrip(')')}"


# --- plane geometry --------------------------------------------------------------------------------------
def _edges(vertices: Sequence[Point]) -> Iterable[tuple[Point, Point]]:
    return zip(vertices, vertices[1:] + vertices[:1])


def _in_polygon(p: Point, vertices: Sequence[Point]) -> bool:
    """Even-odd ray casting; a point on an edge (within 1 micrometre) counts as inside. The edge
    distances are only computed for a point found outside: in flight, inside is the common case."""
    x, y = p
    inside = False
    for (ax, ay), (bx, by) in _edges(vertices):
        if (ay > y) != (by > y):
            cross_x = ax + (y - ay) * (bx - ax) / (by - ay)
            if x < cross_x:
                inside = not inside
    return inside or any(_point_segment_distance(p, a, b) < 1e-6 for a, b in _edges(vertices))


def _point_segment_distance(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    den = dx * dx + dy * dy
    t = 0.0 if den < _EPS else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / den))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def _orient(a: Point, b: Point, c: Point) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Proper crossing (each segment's ends strictly on both sides of the other): touching a vertex
    or running along an edge is not leaving."""
    if (max(a[0], b[0]) < min(c[0], d[0]) or max(c[0], d[0]) < min(a[0], b[0])
            or max(a[1], b[1]) < min(c[1], d[1]) or max(c[1], d[1]) < min(a[1], b[1])):
        return False  # boxes apart: most edges of a large fence, cheaply
    d1, d2 = _orient(c, d, a), _orient(c, d, b)
    d3, d4 = _orient(a, b, c), _orient(a, b, d)
    return d1 * d2 < -_EPS and d3 * d4 < -_EPS
