"""Fly-by turns: the arc that joins two legs at a waypoint, so the track follows the planned polyline.

At a waypoint ``B`` between the legs ``A -> B`` and ``B -> C``, whose bearings differ by the turn
angle ``delta`` (0 to pi), the turn is the circle of radius ``R`` tangent to both legs (a fillet).
It starts ``L = R tan(delta / 2)`` before ``B`` on the incoming leg (the turn anticipation of
ArduPlane's and PX4's waypoint guidance), ends ``L`` after ``B`` on the outgoing leg, and passes
``B`` inside the corner by the corner cut ``R (1 / cos(delta / 2) - 1)`` (5.2 m for 90 degrees at
12.5 m). Nothing else of the plan is cut.

``R`` is the circle the vehicle flies at the leg's speed (``fast_radius_m``) where its cut is no
more than a right angle's at the guidance's ``turn_radius_m`` (turns up to about 74 degrees at
1.5 m/s: no slowing down), else ``turn_radius_m``; made smaller where a leg is too short for its
turn anticipation (each corner may use half of each of its legs), and where the turn is sharper
than a right angle so the cut stays within a right angle's (a sharper turn cuts more on the same
circle: 12.5 m at 120 degrees). The arc is flown no faster than the
circle allows (:func:`autopilot.core.loiter.max_loiter_speed_mps`): the reference slows down before
the turn. Where even the tightest circle at the slowest speed does not fit, the waypoint is flown
over (no corner). A fly-by waypoint counts as reached when the vehicle comes within its acceptance
radius plus the corner cut.
"""

from __future__ import annotations

from math import acos, cos, hypot, pi, tan
from typing import NamedTuple, Sequence

#: Share of a leg one corner's turn anticipation may use (the corner at its other end takes the rest).
LEG_SHARE = 0.5
#: Turns smaller than this [rad] are no corner: the line-of-sight law flies them.
MIN_TURN_RAD = 1e-3


class Corner(NamedTuple):
    """A planned fly-by turn at a waypoint (NED metres, SI)."""

    point: tuple[float, float, float]  #: the waypoint B
    centre_ne: tuple[float, float]  #: the arc's centre (north, east)
    radius_m: float
    clockwise: bool  #: seen from above
    anticipation_m: float  #: L: the arc starts and ends this far from B along the legs
    cut_m: float  #: how far inside the corner the arc passes B
    in_unit: tuple[float, float]  #: unit direction of A -> B (north, east)
    out_unit: tuple[float, float]  #: unit direction of B -> C


def corner_cut_m(radius_m: float, delta_rad: float) -> float:
    """How far inside the corner [m] an arc of ``radius_m`` joining legs ``delta_rad`` apart passes it."""
    return radius_m * (1.0 / cos(0.5 * delta_rad) - 1.0)


def plan_corner(a: Sequence[float], b: Sequence[float], c: Sequence[float], radius_m: float,
                min_radius_m: float, fast_radius_m: float = 0.0) -> Corner | None:
    """The fly-by turn at ``b`` from ``a`` toward ``c`` (module docstring for the radius).

    None (fly over ``b``): no turn to speak of, a zero-length leg, ``radius_m <= 0``, or no circle
    of at least ``min_radius_m`` [m] fits the legs."""
    if radius_m <= 0:
        return None
    max_cut = corner_cut_m(radius_m, 0.5 * pi)
    fast = _plan(a, b, c, fast_radius_m, min_radius_m, max_cut) if fast_radius_m > radius_m else None
    if fast is not None and fast.radius_m == fast_radius_m:
        return fast
    return _plan(a, b, c, radius_m, min_radius_m, max_cut)


def _plan(a: Sequence[float], b: Sequence[float], c: Sequence[float], radius_m: float,
          min_radius_m: float, max_cut_m: float) -> Corner | None:
    n_in, e_in = b[0] - a[0], b[1] - a[1]
    n_out, e_out = c[0] - b[0], c[1] - b[1]
    len_in, len_out = hypot(n_in, e_in), hypot(n_out, e_out)
    if len_in < 1e-6 or len_out < 1e-6:
        return None
    u_in, u_out = (n_in / len_in, e_in / len_in), (n_out / len_out, e_out / len_out)
    delta = acos(max(-1.0, min(1.0, u_in[0] * u_out[0] + u_in[1] * u_out[1])))
    if delta < MIN_TURN_RAD:
        return None
    half_tan = tan(0.5 * delta)
    radius = min(radius_m, LEG_SHARE * min(len_in, len_out) / half_tan, max_cut_m / (1.0 / cos(0.5 * delta) - 1.0))
    if radius < min_radius_m:
        return None
    anticipation = radius * half_tan
    clockwise = u_in[0] * u_out[1] - u_in[1] * u_out[0] > 0.0  # north to east is clockwise
    lam = 1.0 if clockwise else -1.0
    right = (-u_in[1], u_in[0])  # the unit normal to the right of the incoming leg
    start = (b[0] - u_in[0] * anticipation, b[1] - u_in[1] * anticipation)
    centre = (start[0] + lam * radius * right[0], start[1] + lam * radius * right[1])
    cut = corner_cut_m(radius, delta)
    return Corner((float(b[0]), float(b[1]), float(b[2])), centre, radius, clockwise, anticipation, cut, u_in, u_out)


def along_out_m(corner: Corner, north_m: float, east_m: float) -> float:
    """Distance [m] of a point past ``B`` along the outgoing leg (the arc ends at ``anticipation_m``)."""
    return (north_m - corner.point[0]) * corner.out_unit[0] + (east_m - corner.point[1]) * corner.out_unit[1]


def to_go_in_m(corner: Corner, north_m: float, east_m: float) -> float:
    """Distance [m] of a point before ``B`` along the incoming leg (the arc starts at ``anticipation_m``)."""
    return (corner.point[0] - north_m) * corner.in_unit[0] + (corner.point[1] - east_m) * corner.in_unit[1]
