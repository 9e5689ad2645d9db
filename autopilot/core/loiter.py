"""Circle (loiter) guidance for the virtual vehicle: what circle it can fly, and the course law onto it.

Turn dynamics of the model (``autopilot.core.dynamics``): in a steady turn at surge ``u`` and yaw
rate ``r`` the sway settles at ``v = -m11 u r / d22`` (about -8 u r for Table A1: a 40 degree
sideslip at 1.5 m/s and 0.1 rad/s), so the ground speed is ``u sqrt(1 + (m11 r / d22)^2)`` and the
ground-track radius is ``R = u sqrt(1 / r^2 + (m11 / d22)^2)``. Even an unbounded yaw rate gives no
circle tighter than ``u m11 / d22``; with ``r_max = 0.12 rad/s`` the tightest circle at 1.5 m/s is
17.4 m. A loiter therefore keeps ``TURN_MARGIN`` of ``r_max`` for the feedback (the yaw rate lags its
command with the reference's ``k_r``) and flies the circle no faster than it allows.

The law works on the reference's *course* (heading plus sideslip ``atan2(vd, ud)``), not its heading,
so the sideslip of the turn does not widen the circle:
``chi_d = gamma + lam (pi/2 + atan((d - R) / L))`` (``gamma`` the bearing from the centre, ``d`` the
distance, ``lam = +1`` clockwise seen from above), a vector field whose curves meet the circle
tangentially, with its own rate along the motion fed forward. Until the reference has *joined* the
circle (within 5 % of the radius, course within 0.1 rad of the tangent) it gets there another way:
from inside by the entry circle (:meth:`Loiter.entry_circle_radius`), from outside along the tangent
line (``chi_d = gamma + lam (pi - asin(R / d))``), turning round toward the centre when it heads
away, and (the guidance's part) at the speed of a circle of half the radius once within three radii.
A reference that starts on the circle heading straight out at cruise speed still swings out by
about its stopping distance plus a turn radius at the entry speed (1.5 R from 1.5 m/s, measured).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import asin, atan, atan2, cos, hypot, pi, sin, sqrt
from typing import Sequence

from .params import VehicleParams
from .virtual_controls import wrap_angle

#: Speed and yaw-rate loop rates [1/s] of the reference while it loiters or follows a course: the
#: waypoint legs keep the reference's gentle defaults (0.2, 0.3), but onto a circle the yaw rate must
#: build up within metres (at 0.3 1/s the reference flies 3 m straight before it turns) and the
#: speed drop to the entry speed must come before the entry, not during it. The torques stay small
#: (m66 k_r r_max ~ 500 N m against the default layout's 16 kN m).
AGILE_K_U = 0.5
AGILE_K_R = 1.0
#: Share of r_max a loiter may use for the circle's own turn rate; the rest is for the feedback.
TURN_MARGIN = 0.75
#: A reference inside this share of the radius enters by an entry circle (:meth:`Loiter.entry_circle_radius`).
ENTRY_FRACTION = 0.95
#: The reference has joined the circle within this share of the radius and 0.1 rad of its tangent.
JOIN_FRACTION = 0.05
#: The vehicle counts as on the circle within this share of the radius (issue 12: radius + 20 %).
ON_CIRCLE_FRACTION = 0.2


def steady_turn_radius_m(params: VehicleParams, speed_mps: float, yaw_rate_radps: float) -> float:
    """Ground-track radius [m] of the model's steady turn at surge ``speed_mps`` and ``yaw_rate_radps``."""
    k = params.m11 / params.d22
    return speed_mps * sqrt(1.0 / (yaw_rate_radps * yaw_rate_radps) + k * k)


def min_loiter_radius_m(params: VehicleParams, speed_mps: float, r_max_radps: float) -> float:
    """Smallest loiter circle [m] at ``speed_mps`` that leaves the feedback its share of ``r_max``."""
    return steady_turn_radius_m(params, speed_mps, TURN_MARGIN * r_max_radps)


def max_loiter_speed_mps(params: VehicleParams, radius_m: float, r_max_radps: float) -> float:
    """Highest surge speed [m/s] at which a circle of ``radius_m`` is a feasible loiter."""
    return radius_m / steady_turn_radius_m(params, 1.0, TURN_MARGIN * r_max_radps)


class SweptAngle:
    """The angle [rad] a vehicle swept about a centre since it first came onto the circle (within
    ``ON_CIRCLE_FRACTION`` of the radius), positive in the circling direction: 2 pi a turn. The one
    count of a loiter's turns: the guidance's loiter and the mission executor's loiter items use it."""

    def __init__(self) -> None:
        self.swept_rad = 0.0
        self._bearing: float | None = None

    @staticmethod
    def on_circle(position: Sequence[float], centre: Sequence[float], radius_m: float) -> bool:
        """The (north, east, ...) position [m] is within ``ON_CIRCLE_FRACTION`` of the circle."""
        d = hypot(position[0] - centre[0], position[1] - centre[1])
        return abs(d - radius_m) <= ON_CIRCLE_FRACTION * radius_m

    def update(self, position: Sequence[float], centre: Sequence[float], radius_m: float, clockwise: bool) -> bool:
        """Count the swing since the last position; True while on the circle."""
        on = self.on_circle(position, centre, radius_m)
        if self._bearing is None and not on:
            return on
        bearing = atan2(position[1] - centre[1], position[0] - centre[0])  # north toward east: clockwise
        if self._bearing is not None:
            self.swept_rad += (1.0 if clockwise else -1.0) * wrap_angle(bearing - self._bearing)
        self._bearing = bearing
        return on


@dataclass
class Loiter:
    """An active loiter circle and the vehicle's progress around it (NED, depth positive down)."""

    centre: tuple[float, float, float]
    radius_m: float
    clockwise: bool = True
    settled: bool = False  #: the vehicle is on the circle now
    entry_radius_m: float | None = None  #: radius of the entry circle when the loiter started (None: outside)
    joined: bool = False  #: the reference has come onto the loiter circle (latched)
    angle: SweptAngle = field(default_factory=SweptAngle)  #: the vehicle's swing about the centre

    @property
    def swept_rad(self) -> float:
        """Angle [rad] the vehicle swept about the centre since it first came onto the circle."""
        return self.angle.swept_rad

    def plan_entry(self, north_m: float, east_m: float, chi: float) -> None:
        """Plan the way onto the circle from a reference at course ``chi`` [rad] (nothing to plan
        outside ``ENTRY_FRACTION`` of the radius: the vector field brings it in tangentially)."""
        self.entry_radius_m = self.entry_circle_radius(north_m, east_m, chi)

    def entry_circle_radius(self, north_m: float, east_m: float, chi: float) -> float | None:
        """Radius [m] of the entry circle from a point at course ``chi`` [rad]; None outside the entry zone.

        The vector field alone would spiral out of the centre at its full yaw rate and overshoot the
        circle by most of a turn diameter. Instead the reference flies the circle through its
        position, tangent to its course and turning the loiter's way, that touches the loiter circle
        from inside (``rho = (R^2 - |w|^2) / (2 (R + w.n))``, ``w`` the offset from the centre, ``n``
        the unit normal on the turn side): it meets the loiter circle tangentially, in the same
        direction. Planned again at every step, it corrects itself (a reference that turned late
        gets a tighter circle).
        """
        lam = self.direction
        wn, we = north_m - self.centre[0], east_m - self.centre[1]
        if hypot(wn, we) >= ENTRY_FRACTION * self.radius_m:
            return None
        nn, ne = cos(chi + lam * 0.5 * pi), sin(chi + lam * 0.5 * pi)
        return (self.radius_m ** 2 - wn * wn - we * we) / (2.0 * (self.radius_m + wn * nn + we * ne))

    @property
    def direction(self) -> float:
        """+1 clockwise seen from above (bearing from the centre increasing), -1 counter-clockwise."""
        return 1.0 if self.clockwise else -1.0

    def track_vehicle(self, position: Sequence[float]) -> None:
        """Update ``settled`` and ``swept_rad`` from the vehicle's (north, east, ...) position [m]."""
        self.settled = self.angle.update(position, self.centre, self.radius_m, self.clockwise)

    def course(self, north_m: float, east_m: float, chi: float, ground_speed_mps: float,
               lookahead_m: float, min_turn_m: float) -> tuple[float, float]:
        """Course command ``chi_d`` [rad] at a point, and its rate [rad/s] along a motion at course ``chi``.

        ``min_turn_m`` is the tightest turn the reference can fly now (its steady-turn radius at its
        speed and the loiter's share of r_max). Until the reference has joined the circle: from inside
        it flies the entry circle while that circle is feasible, else it turns the way that widens it;
        from outside it heads for the tangent point (the straight line of the shortest way onto the
        circle). On the circle, the vector field.
        """
        lam = self.direction
        dn, de = north_m - self.centre[0], east_m - self.centre[1]
        d = max(hypot(dn, de), 1e-6)
        gamma = atan2(de, dn)
        radius = self.radius_m
        if not self.joined and d < ENTRY_FRACTION * radius:
            rho = self.entry_circle_radius(north_m, east_m, chi)
            if rho >= min_turn_m:
                return chi, lam * ground_speed_mps / rho
            # too tight: turn so the entry circle widens (outward: the loiter's way, inward: the other)
            outward = dn * cos(chi) + de * sin(chi) > 0.0
            return chi + (lam if outward else -lam) * 0.5 * pi, 0.0
        x = (d - radius) / lookahead_m
        if not self.joined and d > radius:
            chi_d, rate = self._tangent_course(d, gamma, chi, ground_speed_mps)
        else:
            chi_d = gamma + lam * (0.5 * pi + atan(x))
            # d gamma / dt and d d / dt of the motion along the field
            gamma_dot = ground_speed_mps * sin(chi - gamma) / max(d, radius * 0.5)
            rate = gamma_dot + lam * ground_speed_mps * cos(chi - gamma) / (lookahead_m * (1.0 + x * x))
        if abs(d - radius) < JOIN_FRACTION * radius and abs(wrap_angle(gamma + lam * 0.5 * pi - chi)) < 0.1:
            self.joined = True
        toward_centre = sin(gamma + pi - chi)  # > 0: the centre is on the right
        if not self.joined and abs(wrap_angle(chi_d - chi)) > 0.5 * pi and abs(toward_centre) > 0.2:
            # turning round: toward the centre, so the turn's diameter lies over the circle, not outside it
            return chi + (0.5 * pi if toward_centre > 0.0 else -0.5 * pi), 0.0
        return chi_d, rate

    def _tangent_course(self, d: float, gamma: float, chi: float, speed: float) -> tuple[float, float]:
        """From outside: the course to the tangent point ``gamma + lam (pi - asin(R / d))`` and its rate
        (zero along the tangent line itself; bounded near the circle, where the line meets it)."""
        lam, radius = self.direction, self.radius_m
        ratio = min(1.0, radius / d)
        chi_d = gamma + lam * (pi - asin(ratio))
        gamma_dot = speed * sin(chi - gamma) / d
        d_dot = speed * cos(chi - gamma)
        rate = gamma_dot + lam * radius * d_dot / (d * d * max(sqrt(1.0 - ratio * ratio), 0.3))
        return chi_d, rate
