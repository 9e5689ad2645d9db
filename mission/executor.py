"""Mission executor: which item the vehicle flies, when it is done, what the guidance must do. No I/O.

The pilot builds a :class:`MissionExecutor` when a mission starts and calls :meth:`~MissionExecutor.update`
once per control tick with the vehicle's position and time. The executor answers with an
:class:`Update`: the guidance command to apply when it changed (:class:`Leg`, :class:`Loiter`,
:class:`HoldHere`), the items completed this tick (for MISSION_ITEM_REACHED), the current item and the
jump counters (for MISSION_CURRENT and the persisted progress, :class:`Progress`).

How the items are flown (validated by :mod:`mission.model` first):

* waypoint: a leg from the previous navigation point (the line the planner drew) to the point, or to
  the point offset sideways by the pass radius; the next waypoint (or the return point of an RTL
  item next) is given too so the guidance turns onto the next leg before the point: a *fly-by*
  waypoint (:mod:`autopilot.core.flyby`). Completed when the vehicle is inside the acceptance radius
  plus the fly-by turn's corner cut (or has passed the point's plane: ``missed``, no
  MISSION_ITEM_REACHED). A hold time or a pass radius makes the point *fly-over*: no corner.
  With a hold time the leg's end is flown at the hold speed, then the vehicle circles the point on
  a circle of acceptance / ``HOLD_MARGIN``, or on the tightest circle it can fly where that is
  larger (the event, a STATUSTEXT, says so); the hold clock runs from when it is on that circle and
  inside the acceptance radius (or that circle's HOLD_MARGIN share); completed when the clock
  reaches the hold time.
* loiters: the guidance goes onto the circle itself; turns are counted from the vehicle's positions
  once it is on the circle (within 20 % of the radius), time from then too.
* delay: circles where it is (the guidance's hold) for the delay.
* DO_JUMP: repeat count = jumps made; counters keyed by the jump's item number.
* DO_CHANGE_SPEED: the speed of the following items. RTL: the nearest rally point, else the origin,
  at the surface.

A loiter is flown no faster than its circle allows: the steady-turn radius is proportional to the
speed, so the highest speed for radius R is ``R / min_radius(1 m/s)``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

from autopilot.core import flyby
from autopilot.core.loiter import SweptAngle
from mission import model as mm

Point = tuple[float, float, float]  # north, east, depth [m]
#: A hold waypoint's leg is flown at the hold speed over this many hold radii before the point.
SLOW_DOWN_RADII = 6.0


@dataclass(frozen=True)
class Step:
    """One mission item in the executor's terms (local NED metres, SI)."""

    seq: int
    command: int
    point: Point = (0.0, 0.0, 0.0)
    acceptance_m: float = 4.0
    hold_s: float = 0.0
    pass_m: float = 0.0   #: signed: positive passes with the point on the right
    radius_m: float = 0.0  #: loiter radius (positive)
    clockwise: bool = True
    turns: float = 0.0
    time_s: float = 0.0
    target: int = 0
    repeat: int = 0
    speed_mps: float | None = None  #: DO_CHANGE_SPEED: the new speed (None: back to cruise)


@dataclass(frozen=True)
class MissionPlan:
    """A validated mission compiled for the executor, the rally points, and where a start begins."""

    steps: tuple[Step, ...] = ()
    rally: tuple[Point, ...] = ()
    cruise_speed_mps: float = 1.5
    min_speed_mps: float = 0.3
    fingerprint: str = ""
    start_seq: int = 0
    start_jumps: tuple[tuple[int, int], ...] = ()  #: (DO_JUMP seq, jumps made) to start with


@dataclass(frozen=True)
class Progress:
    """What is persisted and reported: the current item, the jump counters, the mission's state."""

    fingerprint: str
    seq: int
    jumps: tuple[tuple[int, int], ...] = ()
    state: str = "active"  #: "active" or "complete"

    def to_json(self) -> dict:
        return {"format": "auv-mission-progress/1", "fingerprint": self.fingerprint, "seq": self.seq,
                "jumps": [list(j) for j in self.jumps], "state": self.state}

    @classmethod
    def from_json(cls, d: dict) -> "Progress":
        if d.get("format") != "auv-mission-progress/1":
            raise ValueError(f"format {d.get('format')!r}")
        state = str(d.get("state", "active"))
        if state not in ("active", "complete"):
            raise ValueError(f"state {state!r}")
        return cls(str(d["fingerprint"]), int(d["seq"]), tuple((int(a), int(b)) for a, b in d["jumps"]), state)


# --- guidance commands ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Leg:
    """Fly from ``start`` (None: where the reference is) through ``points`` (n, e, d, acceptance)."""

    points: tuple[tuple[float, float, float, float], ...]
    start: Point | None
    speed_mps: float


@dataclass(frozen=True)
class Loiter:
    """Circle ``centre`` at ``radius_m``, at ``speed_mps`` (what the circle allows)."""

    centre: Point
    radius_m: float
    clockwise: bool
    speed_mps: float


@dataclass(frozen=True)
class HoldHere:
    """Circle where the reference is (the guidance's hold)."""

    speed_mps: float


@dataclass
class Update:
    command: Leg | Loiter | HoldHere | None = None  #: None: keep the last command
    reached: list[int] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    current_seq: int | None = None
    finished: bool = False


# --- compiling ----------------------------------------------------------------------------------------
def fingerprint(mission: mm.Mission) -> str:
    """A short digest of the list: persisted progress only applies to the mission it was made on."""
    text = json.dumps(mission.to_json(), sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def compile_plan(mission: mm.Mission, limits: mm.MissionLimits, cruise_speed_mps: float,
                 rally: mm.Mission | None = None, min_speed_mps: float = 0.3) -> MissionPlan:
    """The plan of a validated mission. ``limits`` gives the origin and the default acceptance radius."""
    o = limits.origin
    steps = tuple(_step(seq, it, limits) for seq, it in enumerate(mission.items))
    pts = tuple(_point(it, o) for it in (rally.items if rally is not None else ()))
    return MissionPlan(steps, tuple((n, e, 0.0) for n, e, _ in pts), cruise_speed_mps, min_speed_mps,
                       fingerprint(mission))


def plan_from_waypoints(waypoints: Sequence, cruise_speed_mps: float, min_speed_mps: float = 0.3) -> MissionPlan:
    """A plan of plain waypoints (guidance :class:`Waypoint` tuples): the pilot's tests and trials."""
    steps = []
    for i, w in enumerate(waypoints):
        seq = w.seq if getattr(w, "seq", None) is not None else i
        if getattr(w, "speed_mps", None) is not None:
            steps.append(Step(seq, mm.CMD_DO_CHANGE_SPEED, speed_mps=float(w.speed_mps)))
        steps.append(Step(seq, mm.CMD_NAV_WAYPOINT, (w.north_m, w.east_m, w.depth_m), w.acceptance_radius_m))
    return MissionPlan(tuple(steps), (), cruise_speed_mps, min_speed_mps, "")


def _point(it: mm.MissionItem, origin: mm.Origin) -> Point:
    n, e = mm.item_ne(it, origin)
    return n, e, max(0.0, mm.item_depth(it, origin))


def _step(seq: int, it: mm.MissionItem, limits: mm.MissionLimits) -> Step:
    c = it.command
    if c == mm.CMD_NAV_WAYPOINT:
        acc = it.param2 if it.param2 > 0 else limits.default_acceptance_m
        if it.param1 > 0 and it.param2 <= 0:
            acc = max(acc, limits.min_hold_acceptance_m)  # the default widened to what can be held
        p3 = 0.0 if math.isnan(it.param3) else it.param3
        return Step(seq, c, _point(it, limits.origin), acc, hold_s=it.param1, pass_m=p3)
    if c in mm.LOITER_COMMANDS:
        r = 0.0 if math.isnan(it.param3) else it.param3
        return Step(seq, c, _point(it, limits.origin), limits.default_acceptance_m, radius_m=abs(r),
                    clockwise=r >= 0, turns=it.param1 if c == mm.CMD_NAV_LOITER_TURNS else 0.0,
                    time_s=it.param1 if c == mm.CMD_NAV_LOITER_TIME else 0.0)
    if c == mm.CMD_NAV_DELAY:
        return Step(seq, c, time_s=it.param1)
    if c == mm.CMD_DO_JUMP:
        return Step(seq, c, target=int(it.param1), repeat=int(it.param2))
    if c == mm.CMD_DO_CHANGE_SPEED:
        return Step(seq, c, speed_mps=None if it.param2 == -2.0 else (it.param2 if it.param2 > 0 else -1.0))
    if c == mm.CMD_NAV_RETURN_TO_LAUNCH:
        return Step(seq, c, acceptance_m=limits.default_acceptance_m)
    raise ValueError(f"item {seq}: command {c} not validated")


# --- the executor ---------------------------------------------------------------------------------------
class MissionExecutor:
    """Flies a :class:`MissionPlan` from ``plan.start_seq`` with ``plan.start_jumps``.

    ``min_radius_m(speed)`` is the guidance's tightest loiter circle at a speed [m/s -> m];
    ``loiter_radius_m`` the configured circle of a loiter item whose radius is 0; ``turn_radius_m``
    the guidance's fly-by turn radius (0: every waypoint flown over).
    """

    def __init__(self, plan: MissionPlan, min_radius_m: Callable[[float], float], first_seq: int | None = None,
                 loiter_radius_m: float = 15.0, turn_radius_m: float = 0.0):
        self.plan = plan
        self._turn_radius = turn_radius_m
        self._min_radius = min_radius_m
        self._default_radius = loiter_radius_m
        self._by_seq = {s.seq: i for i, s in reversed(list(enumerate(plan.steps)))}
        self.jumps: dict[int, int] = dict(plan.start_jumps)
        seq = plan.start_seq if first_seq is None else first_seq
        # the first item at or after ``seq`` (a waypoint list may not start at 0)
        self.index = next((i for i, s in enumerate(plan.steps) if s.seq >= seq), len(plan.steps))
        self.speed = plan.cruise_speed_mps
        self._apply_speeds_before(self.index)
        self.previous: Point | None = None
        self.finished = False
        self._phase = ""        # "" (not begun), "leg", "slow", "circle"
        self._since: float | None = None  # when the clock of the current item started [s]
        self._angle = SweptAngle()

    # --- outputs ----------------------------------------------------------------------------------
    @property
    def current_seq(self) -> int | None:
        if self.index < len(self.plan.steps):
            return self.plan.steps[self.index].seq
        return self.plan.steps[-1].seq if self.plan.steps else None

    def progress(self) -> Progress:
        return Progress(self.plan.fingerprint, self.current_seq or 0, tuple(sorted(self.jumps.items())),
                        "complete" if self.finished else "active")

    # --- the tick -----------------------------------------------------------------------------------
    def update(self, time_s: float, position: Sequence[float]) -> Update:
        """One tick at ``time_s`` [s] with the vehicle at ``position`` (north, east, depth) [m]."""
        out = Update()
        completed = False
        for _ in range(4 * len(self.plan.steps) + 4):  # DO items chain within a tick
            if self.index >= len(self.plan.steps):
                self.finished = True
                break
            step = self.plan.steps[self.index]
            if step.command not in mm.NAV_COMMANDS:
                self._do(step, out)
                continue
            # At most one navigation item completes per tick; the next begins on the next tick. A
            # DO_JUMP loop over a point already reached then takes a tick per pass instead of
            # spinning inside one (issue 20, defect 5: 6 passes per tick, ticks of 224 ms).
            if completed or not self._fly(step, time_s, position, out):
                break
            self._next(step)
            completed = True
        out.current_seq = self.current_seq
        out.finished = self.finished
        return out

    def _next(self, step: Step) -> None:
        self.index += 1
        self._phase, self._since = "", None
        self._angle = SweptAngle()

    def _do(self, step: Step, out: Update) -> None:
        if step.command == mm.CMD_DO_JUMP:
            done = self.jumps.get(step.seq, 0)
            if step.repeat < 0 or done < step.repeat:
                self.jumps[step.seq] = done + 1
                out.events.append(f"item {step.seq}: jump to {step.target} ({done + 1}/"
                                  f"{'forever' if step.repeat < 0 else step.repeat})")
                self.index = self._by_seq[step.target]
                self._apply_speeds_before(self.index)
                return
        elif step.command == mm.CMD_DO_CHANGE_SPEED:
            self._set_speed(step)
        self.index += 1

    def _set_speed(self, step: Step) -> None:
        if step.speed_mps is None:
            self.speed = self.plan.cruise_speed_mps
        elif step.speed_mps > 0:
            self.speed = step.speed_mps

    def _apply_speeds_before(self, index: int) -> None:
        """A start or jump into the middle keeps the speed the list sets before that item."""
        self.speed = self.plan.cruise_speed_mps
        for s in self.plan.steps[:index]:
            if s.command == mm.CMD_DO_CHANGE_SPEED:
                self._set_speed(s)

    # --- navigation items ---------------------------------------------------------------------------
    def _fly(self, step: Step, t: float, pos: Sequence[float], out: Update) -> bool:
        """Advance ``step``; True when it completed this tick."""
        c = step.command
        if c == mm.CMD_NAV_WAYPOINT:
            return self._waypoint(step, t, pos, out)
        if c == mm.CMD_NAV_RETURN_TO_LAUNCH:
            return self._rtl(step, pos, out)
        if c == mm.CMD_NAV_DELAY:
            if self._phase == "":
                self._phase, self._since = "circle", t
                out.command = HoldHere(self.speed)
                out.events.append(f"item {step.seq}: delay {step.time_s:g} s")
            return self._done_if(t - self._since >= step.time_s, step, out)
        return self._loiter(step, t, pos, out)

    def _done_if(self, done: bool, step: Step, out: Update, point: Point | None = None) -> bool:
        if done:
            out.reached.append(step.seq)
            out.events.append(f"item {step.seq} reached")
            if point is not None:
                self.previous = point
        return done

    def _target(self, step: Step, pos: Sequence[float]) -> Point:
        """The point flown: the waypoint, or beside it at the pass radius (left for a positive one)."""
        p = step.point
        if step.pass_m == 0:
            return p
        a = self.previous if self.previous is not None else pos
        dn, de = p[0] - a[0], p[1] - a[1]
        length = math.hypot(dn, de)
        if length < 1e-6:
            return p
        s = step.pass_m / length
        return p[0] + de * s, p[1] - dn * s, p[2]

    def _waypoint(self, step: Step, t: float, pos: Sequence[float], out: Update) -> bool:
        if self._phase == "":
            self._phase = "leg"
            self._aim = self._target(step, pos)
            out.command = self._leg(step, self._aim, self.speed)
            self._cut = self._corner_cut(out.command, pos)
        aim, acc = self._aim, step.acceptance_m
        d = _dist(pos, aim)
        if step.hold_s <= 0:
            if d <= acc + self._cut:
                return self._done_if(True, step, out, step.point)
            if self._past(aim, pos):
                out.events.append(f"item {step.seq} missed (passed outside {acc:g} m)")
                self.previous = step.point
                return True
            return False
        radius, speed = self._hold_circle(acc)
        acc = max(acc, mm.HOLD_MARGIN * radius)  # a radius tighter than the vehicle can circle: its circle
        if self._phase == "leg" and d <= acc + SLOW_DOWN_RADII * radius:
            self._phase = "slow"
            out.command = self._leg(step, aim, speed, alone=True)
        if self._phase == "slow" and (d <= acc or self._past(aim, pos)):
            self._phase = "circle"
            out.command = Loiter(aim, radius, True, speed)
            out.events.append(f"item {step.seq}: holding {step.hold_s:g} s on a {radius:.1f} m circle")
            if radius * mm.HOLD_MARGIN > step.acceptance_m + 1e-9:  # the tightest it can circle (a STATUSTEXT: 50 chars)
                out.events.append(f"item {step.seq}: hold circle {radius:.1f} m > radius {step.acceptance_m:g} m")
        if self._phase == "circle":
            inside = d <= acc and self._angle.on_circle(pos, aim, radius)
            if self._since is None and inside:
                self._since = t
            return self._done_if(self._since is not None and t - self._since >= step.hold_s, step, out, step.point)
        return False

    def _leg(self, step: Step, aim: Point, speed: float, alone: bool = False) -> Leg:
        pts = [(aim[0], aim[1], aim[2], step.acceptance_m)]
        nxt = None if alone or step.hold_s > 0 or step.pass_m != 0 else self._next_point(aim)
        if nxt is not None:
            pts.append(nxt)
        return Leg(tuple(pts), self.previous, speed)

    def _next_point(self, aim: Point) -> tuple[float, float, float, float] | None:
        """(n, e, d, acceptance) the vehicle turns toward at ``aim``: the next item's, when it is a plain
        waypoint or an RTL (its return point from ``aim``); None: ``aim`` is flown over."""
        i = self.index + 1
        if i < len(self.plan.steps):
            s = self.plan.steps[i]
            if s.command == mm.CMD_NAV_WAYPOINT and s.pass_m == 0:
                return (*s.point, s.acceptance_m)
            if s.command == mm.CMD_NAV_RETURN_TO_LAUNCH:
                return (*return_point(self.plan.rally, aim), s.acceptance_m)
        return None

    def _corner_cut(self, leg: Leg, pos: Sequence[float]) -> float:
        """The corner cut [m] of the guidance's fly-by turn at the leg's end (0: flown over)."""
        if len(leg.points) < 2:
            return 0.0
        a = leg.start if leg.start is not None else pos
        corner = flyby.plan_corner(a, leg.points[0], leg.points[1], self._turn_radius,
                                   self._min_radius(self.plan.min_speed_mps), self._min_radius(leg.speed_mps))
        return 0.0 if corner is None else corner.cut_m

    def _past(self, aim: Point, pos: Sequence[float]) -> bool:
        a = self.previous
        if a is None:
            return False
        dn, de = aim[0] - a[0], aim[1] - a[1]
        length_sq = dn * dn + de * de
        return length_sq > 1e-12 and (pos[0] - a[0]) * dn + (pos[1] - a[1]) * de >= length_sq

    def _hold_circle(self, acceptance_m: float) -> tuple[float, float]:
        """Radius [m] and speed [m/s] of a hold's circle: inside ``acceptance_m``, or the tightest
        circle the vehicle can fly (at its lowest speed) where that is larger."""
        radius = max(acceptance_m / mm.HOLD_MARGIN, self._min_radius(self.plan.min_speed_mps))
        return radius, self._speed_for(radius)

    def _speed_for(self, radius_m: float) -> float:
        per_mps = self._min_radius(1.0)
        fits = radius_m / per_mps if per_mps > 0 else self.speed
        return max(self.plan.min_speed_mps, min(self.speed, fits))

    def _loiter(self, step: Step, t: float, pos: Sequence[float], out: Update) -> bool:
        r = step.radius_m if step.radius_m > 0 else self._default_radius
        if self._phase == "":
            self._phase = "circle"
            out.command = Loiter(step.point, r, step.clockwise, self._speed_for(r))
            out.events.append(f"item {step.seq}: loiter on {r:g} m")
        on = self._angle.update(pos, step.point, r, step.clockwise)
        if on and self._since is None:
            self._since = t
        if step.command == mm.CMD_NAV_LOITER_TURNS:
            return self._done_if(self._angle.swept_rad >= 2 * math.pi * step.turns, step, out, step.point)
        if step.command == mm.CMD_NAV_LOITER_TIME:
            return self._done_if(self._since is not None and t - self._since >= step.time_s, step, out, step.point)
        return False  # LOITER_UNLIM: until the operator moves the mission on

    def _rtl(self, step: Step, pos: Sequence[float], out: Update) -> bool:
        if self._phase == "":
            self._phase = "leg"
            home = self._aim = return_point(self.plan.rally, pos)
            out.command = Leg(((home[0], home[1], home[2], step.acceptance_m),), self.previous, self.speed)
            out.events.append(f"item {step.seq}: return to {home[0]:.0f} N {home[1]:.0f} E")
        return self._done_if(_dist(pos, self._aim) <= step.acceptance_m, step, out, self._aim)


def return_point(rally: Sequence[Point], pos: Sequence[float]) -> Point:
    """Where a return goes from ``pos`` (north, east [m]): the rally point nearest horizontally, else
    the origin (at the surface). The mission's RTL item and the pilot's RETURN mode both use it."""
    if not rally:
        return (0.0, 0.0, 0.0)
    return min(rally, key=lambda p: math.hypot(p[0] - pos[0], p[1] - pos[1]))


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
