"""Waypoint and setpoint guidance: steers the virtual vehicle so the reference stays feasible (spec F.3).

The guidance never produces a reference directly: it sets the commands ``(U, theta_c, r_c)`` of a
:class:`~autopilot.core.reference.CommandedReferenceTorques` law once per control step, and the
virtual vehicle integrates them. Assumption 1 holds by construction (``ud`` held near a cruise speed
``>= ud_min``; ``vd``, ``wd`` are the model's own small responses), and the reference states stay
continuous when a leg switches (only the commands jump).

* heading: line of sight along the active leg, ``psi_c = bearing + atan(-e_cross / lookahead)``,
  ``r_c = sat(k_psi wrap(psi_c - psd), r_max)``;
* depth: line of sight in the vertical plane,
  ``theta_c = -atan2(z_leg(along + lookahead) - zd, lookahead)``, clipped to +-theta_max;
* after the last waypoint, for a position setpoint, on :meth:`WaypointGuidance.hold` and
  :meth:`WaypointGuidance.loiter_at`, the reference loiters on a circle around the point (an
  underactuated vehicle cannot hover): the course law of :mod:`autopilot.core.loiter`, no faster
  than the circle allows;
* a velocity setpoint is flown as a course over ground: the loop closes on the reference's course
  (heading plus sideslip), so the sideslip after a turn does not bend the ground track.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import atan, atan2, cos, hypot, sin, sqrt
from typing import NamedTuple, Sequence

from .controller import ReferenceSample
from . import flyby
from . import loiter as circle
from .params import ConfigError, VehicleParams
from .reference import CommandedReferenceTorques, VirtualVehicle
from .virtual_controls import wrap_angle


class Waypoint(NamedTuple):
    """A 3-D waypoint in the local NED frame: north, east [m], depth [m, positive down]."""

    north_m: float
    east_m: float
    depth_m: float
    acceptance_radius_m: float = 4.0
    speed_mps: float | None = None  #: cruise speed from this waypoint on (DO_CHANGE_SPEED); None keeps it
    seq: int | None = None  #: mission item sequence number it came from


@dataclass(frozen=True)
class GuidanceSettings:
    """Guidance law settings (SI)."""

    cruise_speed_mps: float = 1.5
    min_speed_mps: float = 0.3  #: ud_min > 0 of Assumption 1
    lookahead_m: float = 8.0
    k_psi: float = 0.5  #: heading error to yaw-rate command [1/s]
    r_max_radps: float = 0.12
    theta_max_rad: float = 0.35
    loiter_radius_m: float = 15.0
    #: a position setpoint's reference comes this close to the point before it loiters about it
    approach_distance_m: float = 1.0
    #: fly-by turns at intermediate waypoints on a circle of at most this radius [m] (cruise speed
    #: over r_max: 12.5 m at 1.5 m/s and 0.12 rad/s); 0 flies every waypoint over (:mod:`autopilot.core.flyby`)
    turn_radius_m: float = 12.5

    def __post_init__(self) -> None:
        for name in ("cruise_speed_mps", "min_speed_mps", "lookahead_m", "k_psi", "r_max_radps",
                     "theta_max_rad", "loiter_radius_m", "approach_distance_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v == v and 0 < v < float("inf")):
                raise ConfigError(f"guidance.{name}: must be a finite number > 0, got {v!r}")
        if not (isinstance(self.turn_radius_m, (int, float)) and 0 <= self.turn_radius_m < float("inf")):
            raise ConfigError(f"guidance.turn_radius_m: must be a finite number >= 0, got {self.turn_radius_m!r}")
        if self.cruise_speed_mps < self.min_speed_mps:
            raise ConfigError("guidance.cruise_speed_mps: must be >= min_speed_mps")
        if not APPROACH_RANGE_M[0] <= self.approach_distance_m <= APPROACH_RANGE_M[1]:
            raise ConfigError(f"guidance.approach_distance_m: must be in [{APPROACH_RANGE_M[0]:g}, "
                              f"{APPROACH_RANGE_M[1]:g}] m, got {self.approach_distance_m!r}")


#: Within this many loiter radii of the centre, the reference slows to its entry speed until it is on the circle.
SLOW_APPROACH_RADII = 3.0

#: A velocity setpoint slower than this [m/s] horizontally has no direction: its yaw gives the course.
DIRECTIONLESS_MPS = 0.05

#: A hold entered while turning left faster than this [rad/s] circles counter-clockwise.
HOLD_TURN_DEADBAND_RADPS = 0.01

#: Before a fly-by turn the reference slows to the turn's speed over this many time constants of
#: the agile speed loop (1 / AGILE_K_U): within 5 % of it when the arc begins.
SLOW_DOWN_TIME_CONSTANTS = 3.0

#: Range of ``guidance.approach_distance_m`` (and GUI_APPR_DIST) [m].
APPROACH_RANGE_M = (0.1, 50.0)


@dataclass
class _Progress:
    """Vehicle progress through the waypoint list (what a mission reports)."""

    next_index: int = 0
    reached: list[int] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)


class WaypointGuidance:
    """Virtual vehicle steered through 3-D waypoints, or toward a streamed setpoint.

    Parameters
    ----------
    nominal:
        Nominal vehicle parameters (the virtual vehicle's model).
    start_state:
        Vehicle state (10, SI) the reference starts from: same pose, ``ud = min_speed``.
    waypoints:
        The list to fly; empty means loiter at the start point.
    """

    def __init__(
        self,
        nominal: VehicleParams,
        start_state: Sequence[float],
        waypoints: Sequence[Waypoint] = (),
        settings: GuidanceSettings | None = None,
        max_step: float = 0.0025,
    ):
        self.settings = settings or GuidanceSettings()
        x, y, z, _, psi = (float(v) for v in start_state[:5])
        sd0 = (x, y, z, 0.0, psi, self.settings.min_speed_mps, 0.0, 0.0, 0.0, 0.0)
        self.law = CommandedReferenceTorques(speed_mps=self.settings.cruise_speed_mps)
        self.vehicle = VirtualVehicle(nominal, sd0, self.law, max_step)
        self._speed = self.settings.cruise_speed_mps
        self._leg_gains = (self.law.k_u, self.law.k_r)
        self.waypoints: list[Waypoint] = []
        self._velocity_target = self._turn = self._corner = None
        self.active = 0
        self.set_waypoints(waypoints, start=(x, y, z))

    # --- inputs ------------------------------------------------------------------------------------
    def set_waypoints(self, waypoints: Sequence[Waypoint], start: Sequence[float] | None = None) -> None:
        """Fly ``waypoints`` from ``start`` (None: the current reference position).

        A list that goes on with the route being flown (it starts at the corner the reference is
        turning through or coming up to, toward the same next waypoint: a mission executor moving on
        to its next item) keeps the turn, so a fly-by corner is flown once, whole."""
        new = [Waypoint(*w) for w in waypoints]
        if start is not None and self._continue_route(new, start):
            return
        self.waypoints = new
        sd = self.vehicle.sd
        self._leg_start = tuple(start) if start is not None else (sd[0], sd[1], sd[2])
        self._route_start = self._leg_start
        self.active = 0
        self.progress = _Progress()
        self._hold_point = self._leg_start
        self._velocity_target: tuple[float, float, float, float | None] | None = None
        self._approach_m: float | None = None
        self._loiter: circle.Loiter | None = None
        self._turn: flyby.Corner | None = None  # the fly-by arc being flown
        self._cuts: dict[int, float] = {}  # waypoint index -> corner cut [m] of its fly-by turn
        self._apply_speed(0)
        self._plan_corner()
        if not self.waypoints:
            self._start_loiter(self._hold_point, None, True)

    def _continue_route(self, new: list[Waypoint], start: Sequence[float]) -> bool:
        if self._velocity_target is not None or self.active >= len(self.waypoints) or not new:
            return False
        target = self.waypoints[self.active]
        if self._turn is not None and _same(start, self._leg_start) and _same(new[0], target):
            self.waypoints = new  # already turning onto the new list's first leg
        elif (self._corner is not None and _same(start, target) and self.active + 1 < len(self.waypoints)
              and _same(new[0], self.waypoints[self.active + 1])):
            self.waypoints = [target, *new]  # still coming up to the corner at ``start``
        else:
            return False
        self.active, self.progress, self._cuts = 0, _Progress(), {}
        self._apply_speed(0)
        self._plan_corner()
        return True

    def set_position_target(self, north_m: float, east_m: float, depth_m: float, radius_m: float = 4.0,
                            approach_m: float | None = None) -> None:
        """Go to a point until the reference is within ``approach_m`` [m] of it (None: the configured
        ``approach_distance_m``), then loiter around it; ``radius_m`` is the point's acceptance radius."""
        approach = self.settings.approach_distance_m if approach_m is None else approach_m
        _check_positive(approach, "approach_m")
        self.set_waypoints([Waypoint(north_m, east_m, depth_m, radius_m)])
        self._approach_m = approach

    def set_velocity_target(self, vn: float, ve: float, vd: float, yaw: float | None = None) -> None:
        """Follow a NED velocity [m/s] as a course over ground (speed clamped to >= min speed).

        ``yaw`` [rad] is the course only when the horizontal velocity has no direction (below
        ``DIRECTIONLESS_MPS``): the heading of this underactuated vehicle follows its path (it has
        no sway force), and MAVSDK's ``VelocityNedYaw`` always sends a yaw, 0 unless the user sets it."""
        self.waypoints, self._loiter, self._turn, self._corner = [], None, None, None
        self._velocity_target = (vn, ve, vd, yaw)

    def set_speed(self, speed_mps: float) -> None:
        """Speed command [m/s] for the following legs and loiters (a waypoint's own speed still wins)."""
        _check_positive(speed_mps, "speed_mps")
        self._speed = float(speed_mps)
        self.law.speed_mps = max(self.settings.min_speed_mps, self._speed)

    def hold(self) -> None:
        """Loiter around the current reference position (stream lost, mission paused)."""
        sd = self.vehicle.sd
        self.waypoints, self._velocity_target, self._turn, self._corner = [], None, None, None
        self._hold_point = (sd[0], sd[1], sd[2])
        # circle the way the reference is already turning: reversing a turn costs the sway's
        # 15 s time constant (m22 / d22) and carries the reference out of the circle meanwhile
        self._start_loiter(self._hold_point, None, sd[9] > -HOLD_TURN_DEADBAND_RADPS)

    def loiter_at(self, north_m: float, east_m: float, depth_m: float, radius_m: float | None = None,
                  clockwise: bool = True) -> None:
        """Circle the point at ``radius_m`` [m], clockwise seen from above when ``clockwise``.

        A radius below :meth:`min_loiter_radius_m` at the speed command is refused (ConfigError);
        None is the configured ``loiter_radius_m``, flown no faster than it allows (15 m: 1.09 m/s)."""
        if radius_m is not None:
            _check_positive(radius_m, "radius_m")
            r_min = self.min_loiter_radius_m()
            if radius_m < r_min:
                raise ConfigError(f"radius_m: {radius_m:g} m is tighter than this vehicle can circle at "
                                  f"{max(self.settings.min_speed_mps, self._speed):g} m/s (at least {r_min:.1f} m)")
        self.waypoints, self._velocity_target, self._turn, self._corner = [], None, None, None
        self._hold_point = (float(north_m), float(east_m), float(depth_m))
        self._start_loiter(self._hold_point, radius_m, clockwise)

    def min_loiter_radius_m(self, speed_mps: float | None = None) -> float:
        """Smallest circle [m] the reference can loiter on at ``speed_mps`` (None: the speed command)."""
        speed = max(self.settings.min_speed_mps, self._speed if speed_mps is None else speed_mps)
        return circle.min_loiter_radius_m(self.vehicle.params, speed, self.settings.r_max_radps)

    def _start_loiter(self, centre: Sequence[float], radius_m: float | None, clockwise: bool) -> None:
        radius = self.settings.loiter_radius_m if radius_m is None else float(radius_m)
        self._loiter = circle.Loiter((centre[0], centre[1], centre[2]), radius, clockwise)
        self._loiter.plan_entry(self.vehicle.sd[0], self.vehicle.sd[1], self._course())

    # --- outputs -----------------------------------------------------------------------------------
    @property
    def loiter_angle_rad(self) -> float:
        """Angle [rad] the vehicle swept about the loiter centre since it first came onto the circle
        (within 20 % of the radius; positive in the loiter direction, 2 pi a turn); 0 when not loitering."""
        return self._loiter.swept_rad if self._loiter is not None else 0.0

    @property
    def loiter_settled(self) -> bool:
        """The vehicle (last position given to update_vehicle_progress) is on the loiter circle."""
        return self._loiter is not None and self._loiter.settled

    @property
    def finished(self) -> bool:
        """The reference has passed the last waypoint and is loitering."""
        return self._velocity_target is None and self.active >= len(self.waypoints)

    def sample(self) -> ReferenceSample:
        return self.vehicle.sample()

    def step(self, dt: float) -> ReferenceSample:
        """Update the commands from the current reference, advance it by ``dt`` [s], return the new sample."""
        self._update_commands()
        self.vehicle.advance(dt)
        return self.vehicle.sample()

    def update_vehicle_progress(self, position: Sequence[float]) -> list[tuple[str, int]]:
        """Check the *vehicle* position (north, east, depth) against the waypoints, in order.

        Returns the new events ``("reached" | "missed", index)``. A waypoint is reached when the
        vehicle comes inside its acceptance radius (a fly-by waypoint's plus its corner cut); it is missed when the reference has already
        switched past it and the vehicle has passed the waypoint's plane (along-track beyond the leg
        end) without coming inside the radius.
        """
        events: list[tuple[str, int]] = []
        pr = self.progress
        while pr.next_index < len(self.waypoints):
            i = pr.next_index
            wp = self.waypoints[i]
            d = sqrt((position[0] - wp.north_m) ** 2 + (position[1] - wp.east_m) ** 2 + (position[2] - wp.depth_m) ** 2)
            if d <= wp.acceptance_radius_m + self._cuts.get(i, 0.0):
                pr.reached.append(i)
                events.append(("reached", i))
            elif self.active > i and self._vehicle_past(i, position):
                pr.missed.append(i)
                events.append(("missed", i))
            else:
                break
            pr.next_index += 1
        if self._loiter is not None and self._velocity_target is None and self.active >= len(self.waypoints):
            self._loiter.track_vehicle(position)
        return events

    def _vehicle_past(self, i: int, position: Sequence[float]) -> bool:
        a = self._route_start if i == 0 else self.waypoints[i - 1][:3]
        b = self.waypoints[i]
        dn, de, dd = b.north_m - a[0], b.east_m - a[1], b.depth_m - a[2]
        length_sq = dn * dn + de * de + dd * dd
        if length_sq < 1e-12:
            return True
        along = (position[0] - a[0]) * dn + (position[1] - a[1]) * de + (position[2] - a[2]) * dd
        return along >= length_sq

    # --- guidance law ------------------------------------------------------------------------------
    def _apply_speed(self, index: int) -> None:
        for wp in self.waypoints[: index + 1]:
            if wp.speed_mps is not None:
                self._speed = wp.speed_mps
        self.law.speed_mps = max(self.settings.min_speed_mps, self._speed)

    def _update_commands(self) -> None:
        s = self.settings
        xd, yd, zd, _, psd = self.vehicle.sd[:5]
        self.law.k_u, self.law.k_r = circle.AGILE_K_U, circle.AGILE_K_R
        if self._velocity_target is not None:
            self._follow_velocity(psd, zd)
            return
        self._advance_leg(xd, yd, zd)
        if self.active >= len(self.waypoints):
            if self._loiter is None:
                self._start_loiter(self._hold_point, None, True)
            self._fly_loiter()
            return
        a, b = self._leg_start, self.waypoints[self.active]
        dn, de = b.north_m - a[0], b.east_m - a[1]
        length = hypot(dn, de)
        bearing = atan2(de, dn) if length > 1e-6 else psd
        cb, sb = cos(bearing), sin(bearing)
        along = (xd - a[0]) * cb + (yd - a[1]) * sb
        cross = -(xd - a[0]) * sb + (yd - a[1]) * cb
        frac = 1.0 if length < 1e-6 else min(1.0, max(0.0, (along + s.lookahead_m) / length))
        z_ahead = a[2] + frac * (b.depth_m - a[2])
        theta_c = -atan2(z_ahead - zd, s.lookahead_m)
        if self._turn is not None and flyby.along_out_m(self._turn, xd, yd) >= self._turn.anticipation_m:
            self._turn = None  # the arc ends on this leg
        if self._turn is not None:
            self._fly_turn(theta_c)
            return
        self._slow_for_corner(xd, yd)
        self._set_heading(bearing + atan(-cross / s.lookahead_m), psd, theta_c)

    def _plan_corner(self) -> None:
        """The fly-by turn at the end of the active leg (None: the waypoint is flown over)."""
        self._corner = None
        i = self.active
        if self._approach_m is not None or i + 1 >= len(self.waypoints):
            return
        s = self.settings
        b, c = self.waypoints[i], self.waypoints[i + 1]
        self._corner = flyby.plan_corner(self._leg_start, b[:3], c[:3], s.turn_radius_m,
                                         self.min_loiter_radius_m(s.min_speed_mps), self.min_loiter_radius_m())
        if self._corner is not None:
            self._cuts[i] = self._corner.cut_m

    def _turn_speed(self, corner: flyby.Corner) -> float:
        """The speed [m/s] the arc allows (no faster than the speed command)."""
        s = self.settings
        cap = circle.max_loiter_speed_mps(self.vehicle.params, corner.radius_m, s.r_max_radps)
        return max(s.min_speed_mps, min(self._speed, cap))

    def _slow_for_corner(self, xd: float, yd: float) -> None:
        """Leg gains and speed, or the agile ones and the turn's speed when the corner is near."""
        corner, ud = self._corner, self.vehicle.sd[5]
        slow_m = SLOW_DOWN_TIME_CONSTANTS / circle.AGILE_K_U * max(ud, 0.0)
        if corner is not None and flyby.to_go_in_m(corner, xd, yd) <= corner.anticipation_m + slow_m:
            self.law.speed_mps = self._turn_speed(corner)
            return
        self.law.k_u, self.law.k_r = self._leg_gains
        self.law.speed_mps = max(self.settings.min_speed_mps, self._speed)

    def _fly_turn(self, theta_c: float) -> None:
        """Along the fly-by arc: the loiter's vector field on the arc's circle, at the turn's speed."""
        t, s = self._turn, self.settings
        ud, vd = self.vehicle.sd[5:7]
        self.law.speed_mps = self._turn_speed(t)
        arc = circle.Loiter((t.centre_ne[0], t.centre_ne[1], t.point[2]), t.radius_m, t.clockwise, joined=True)
        chi_d, rate = arc.course(self.vehicle.sd[0], self.vehicle.sd[1], self._course(), hypot(ud, vd),
                                 s.lookahead_m, 0.0)
        self._set_course(chi_d, rate, theta_c)

    def _follow_velocity(self, psd: float, zd: float) -> None:
        s = self.settings
        vn, ve, vdown, yaw = self._velocity_target
        speed = max(s.min_speed_mps, hypot(vn, ve))
        theta_c = -atan2(vdown, speed)
        self.law.speed_mps = speed
        if hypot(vn, ve) < DIRECTIONLESS_MPS:
            course = yaw if yaw is not None else self._course()
        else:
            course = atan2(ve, vn)
        self._set_course(course, 0.0, theta_c)

    def _advance_leg(self, xd: float, yd: float, zd: float) -> None:
        while self.active < len(self.waypoints):
            corner = self._corner
            if corner is not None and flyby.to_go_in_m(corner, xd, yd) <= corner.anticipation_m:
                self._next_leg()
                self._turn = corner  # the turn starts before the waypoint
                continue
            a, b = self._leg_start, self.waypoints[self.active]
            d = sqrt((xd - b.north_m) ** 2 + (yd - b.east_m) ** 2 + (zd - b.depth_m) ** 2)
            dn, de = b.north_m - a[0], b.east_m - a[1]
            length = hypot(dn, de)
            along = ((xd - a[0]) * dn + (yd - a[1]) * de) / length if length > 1e-6 else 0.0
            switch_m = b.acceptance_radius_m if self._approach_m is None else self._approach_m
            if d > switch_m and (length < 1e-6 or along < length):
                return
            self._next_leg()

    def _next_leg(self) -> None:
        b = self.waypoints[self.active]
        self._leg_start = (b.north_m, b.east_m, b.depth_m)
        self._hold_point = self._leg_start
        self.active += 1
        self._apply_speed(self.active)
        self._plan_corner()
        if self.active >= len(self.waypoints):
            self._start_loiter(self._hold_point, None, True)

    def _fly_loiter(self) -> None:
        s, lo = self.settings, self._loiter
        xd, yd, zd, _, _, ud, vd = self.vehicle.sd[:7]
        # no faster than the circle allows (a default radius may be tighter than the speed command's);
        # until it has joined the circle near it, at the speed of the entry circle (a turn of half the
        # radius gets onto the circle from anywhere inside it)
        radius = lo.radius_m
        if not lo.joined and hypot(xd - lo.centre[0], yd - lo.centre[1]) < SLOW_APPROACH_RADII * lo.radius_m:
            radius = min(lo.entry_radius_m or radius, 0.5 * radius)
        cap = circle.max_loiter_speed_mps(self.vehicle.params, radius, s.r_max_radps)
        self.law.speed_mps = max(s.min_speed_mps, min(self._speed, cap))
        min_turn = circle.min_loiter_radius_m(self.vehicle.params, max(ud, 1e-3), s.r_max_radps)
        chi_d, rate = lo.course(xd, yd, self._course(), hypot(ud, vd), s.lookahead_m, min_turn)
        self._set_course(chi_d, rate, -atan2(lo.centre[2] - zd, s.lookahead_m))

    def _course(self) -> float:
        """The reference's course over ground [rad]: heading plus the sideslip ``atan2(vd, ud)``."""
        psd, ud, vd = self.vehicle.sd[4], self.vehicle.sd[5], self.vehicle.sd[6]
        return psd + atan2(vd, ud)

    def _sideslip_rate(self) -> float:
        """d/dt atan2(vd, ud) [rad/s] of the reference now (its derivative is exact: the model's)."""
        sd = self.vehicle.sd
        ud, vd = sd[5], sd[6]
        rate = self.vehicle.rate(self.vehicle.time, sd)
        return (ud * rate[6] - vd * rate[5]) / max(ud * ud + vd * vd, 1e-6)

    def _set_heading(self, psi_c: float, psd: float, theta_c: float) -> None:
        """Yaw-rate and pitch commands from a heading command ``psi_c`` [rad] (the leg's line of sight)."""
        s = self.settings
        r_c = s.k_psi * wrap_angle(psi_c - psd)
        self.law.yaw_rate_radps = max(-s.r_max_radps, min(s.r_max_radps, r_c))
        self.law.pitch_rad = max(-s.theta_max_rad, min(s.theta_max_rad, theta_c))

    def _set_course(self, chi_c: float, rate_ff: float, theta_c: float) -> None:
        """Yaw-rate and pitch commands from a course command ``chi_c`` [rad] and its rate [rad/s]."""
        s = self.settings
        # course = heading + sideslip, so the yaw rate is the course rate less the sideslip's rate
        # (the sway decays over m22 / d22 ~ 15 s after a turn: without this the course lags 5 degrees)
        r_c = rate_ff - self._sideslip_rate() + s.k_psi * wrap_angle(chi_c - self._course())
        self.law.yaw_rate_radps = max(-s.r_max_radps, min(s.r_max_radps, r_c))
        self.law.pitch_rad = max(-s.theta_max_rad, min(s.theta_max_rad, theta_c))



def _same(p: Sequence[float], q: Sequence[float]) -> bool:
    """Two points (north, east, depth, ...) [m] are the same point."""
    return all(abs(float(p[k]) - float(q[k])) < 1e-6 for k in range(3))


def _check_positive(value: float, name: str) -> None:
    if not (isinstance(value, (int, float)) and value == value and 0 < value < float("inf")):
        raise ConfigError(f"{name}: must be a finite number > 0, got {value!r}")
