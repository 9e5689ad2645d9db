"""The pilot's guidance: a plan or a target in; each tick a reference out, then the mission's progress.
No I/O, no clock.

The pilot drives one :class:`Guidance` through five calls: :meth:`~Guidance.start` (a new flight,
holding where the vehicle is), :meth:`~Guidance.set_target` (what a mode flies: :data:`HOLD`, a
:class:`GoTo` point, a GUIDED :class:`PositionTarget` or :class:`VelocityTarget`),
:meth:`~Guidance.set_plan` (a mission, flown by :class:`mission.executor.MissionExecutor`) or
:meth:`~Guidance.set_reference` (a reference scenario instead), and per tick
:meth:`~Guidance.reference` (what the controller tracks this tick) and, once the controller has taken
it, :meth:`~Guidance.step` (advance the reference one period; with a plan, the vehicle's progress
through it: items reached, the executor's next command handed to the waypoint guidance, the end).

Inside, the waypoint guidance of :mod:`autopilot.core.guidance` flies legs, fly-by turns and loiters;
this module is the one place that turns the executor's commands into its calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

from autopilot.core.controller import ReferenceSample
from autopilot.core.guidance import GuidanceSettings, Waypoint, WaypointGuidance
from autopilot.core.params import ConfigError, VehicleParams
from mission import executor as mex


@dataclass(frozen=True)
class Hold:
    """Circle where the reference is (HOLD, GUIDED before its first setpoint, a mission's end)."""


#: The one :class:`Hold` target.
HOLD = Hold()


@dataclass(frozen=True)
class GoTo:
    """Fly from the reference to ``point`` (north, east, depth [m]), then circle it (RETURN, SURFACE)."""

    point: tuple[float, float, float]
    acceptance_m: float


@dataclass(frozen=True)
class PositionTarget:
    """A GUIDED position: go there until the reference is within ``approach_m`` [m], then circle it."""

    north_m: float
    east_m: float
    depth_m: float
    radius_m: float  #: the point's acceptance radius
    approach_m: float


@dataclass(frozen=True)
class VelocityTarget:
    """A GUIDED velocity [m/s] (NED), flown as a course over ground; ``yaw_rad`` when it has no direction."""

    vn_mps: float
    ve_mps: float
    vd_mps: float
    yaw_rad: float | None = None


Target = Hold | GoTo | PositionTarget | VelocityTarget


@dataclass
class MissionStep:
    """What one tick of a plan did: for MISSION_ITEM_REACHED, MISSION_CURRENT and the persisted progress."""

    reached: list[int] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    current_seq: int | None = None
    progress: mex.Progress | None = None
    finished: bool = False  #: the plan is done: the guidance holds, and flies no plan any more


class Guidance:
    """The reference the pilot's controller tracks, and the mission it flies (module docstring).

    ``vehicle``: the nominal model of the virtual vehicle; ``dt`` [s]: the control period, the step
    of the reference; ``settings()``: the guidance settings as they stand (read from the parameters
    when a waypoint guidance is made: at the start of a flight, and when a reference scenario ends)."""

    def __init__(self, vehicle: VehicleParams, dt: float, settings: Callable[[], GuidanceSettings]):
        self._vehicle = vehicle
        self.dt = dt
        self._settings = settings
        self._ref: Any = None  #: WaypointGuidance, or a reference scenario's reference
        self._executor: mex.MissionExecutor | None = None

    # --- in ----------------------------------------------------------------------------------------
    def start(self, nav: Sequence[float]) -> None:
        """A new flight from the vehicle's state ``nav``: the reference starts there, holding."""
        self._ref = WaypointGuidance(self._vehicle, nav, (), self._settings(), self.dt)
        self._ref.hold()
        self._executor = None

    def set_target(self, target: Target | None, nav: Sequence[float]) -> None:
        """Fly ``target`` (None: keep what is flown) instead of any plan. A reference scenario gives
        way to the waypoint guidance, started at the vehicle's state ``nav``."""
        g = self._waypoints(nav)
        self._executor = None
        if target is None:
            return
        if isinstance(target, Hold):
            g.hold()
        elif isinstance(target, GoTo):
            g.set_waypoints([Waypoint(*target.point, target.acceptance_m)])
        elif isinstance(target, PositionTarget):
            g.set_position_target(target.north_m, target.east_m, target.depth_m, target.radius_m, target.approach_m)
        else:
            g.set_velocity_target(target.vn_mps, target.ve_mps, target.vd_mps, target.yaw_rad)

    def set_plan(self, plan: mex.MissionPlan | None, first_seq: int | None, nav: Sequence[float],
                 waypoints: Sequence[Waypoint] = ()) -> mex.MissionPlan:
        """Fly ``plan`` (None: a plan of plain ``waypoints``) from item ``first_seq`` (None: where the
        plan says a start or resume begins); returns the plan flown (:attr:`current_seq`: its item)."""
        g = self._waypoints(nav)
        if plan is None:
            plan = mex.plan_from_waypoints(waypoints, g.settings.cruise_speed_mps, g.settings.min_speed_mps)
        elif first_seq is not None and first_seq != plan.start_seq:
            plan = replace(plan, start_jumps=())  # a start elsewhere than the resume point: counters afresh
        self._executor = mex.MissionExecutor(plan, self.min_loiter_radius_m, first_seq, g.settings.loiter_radius_m,
                                             g.settings.turn_radius_m)
        return plan

    def set_reference(self, reference) -> None:
        """Track a reference scenario's reference (``sample()``, ``step(dt)``) instead of any plan."""
        self._ref, self._executor = reference, None

    # --- out ---------------------------------------------------------------------------------------
    def reference(self) -> ReferenceSample:
        """The reference for this tick."""
        return self._ref.sample()

    def step(self, nav: Sequence[float], time_s: float) -> MissionStep | None:
        """After the controller took this tick's reference: advance the reference one period and, with
        a plan, check the vehicle at ``nav`` (its position) against it at ``time_s`` [s]. None: no plan."""
        self._ref.step(self.dt)
        ex = self._executor
        if ex is None:
            return None
        g = self._ref
        g.update_vehicle_progress(nav[:3])  # the guidance tracks the vehicle about its loiter circle
        up = ex.update(time_s, nav[:3])
        events: list[str] = []
        if up.command is not None:
            self._fly(up.command, events)
        events.extend(up.events)
        if up.finished:
            self._executor = None
            g.hold()
        return MissionStep(up.reached, events, up.current_seq, ex.progress(), up.finished)

    @property
    def current_seq(self) -> int | None:
        """The plan's current item (None: no plan flown)."""
        return self._executor.current_seq if self._executor is not None else None

    def min_loiter_radius_m(self, speed_mps: float | None = None) -> float:
        """The waypoint guidance's tightest circle [m] at ``speed_mps`` (None: its speed command)."""
        return self._ref.min_loiter_radius_m(speed_mps)

    @property
    def flown(self):
        """What is flown now: the :class:`~autopilot.core.guidance.WaypointGuidance`, or a scenario's reference."""
        return self._ref

    # --- inside ------------------------------------------------------------------------------------
    def _waypoints(self, nav: Sequence[float]) -> WaypointGuidance:
        if not isinstance(self._ref, WaypointGuidance):  # leaving a reference scenario
            self._ref = WaypointGuidance(self._vehicle, nav, (), self._settings(), self.dt)
        return self._ref

    def _fly(self, cmd, events: list[str]) -> None:
        """Hand the executor's command to the waypoint guidance (its loiter API: loiter_at, set_speed)."""
        g = self._ref
        if isinstance(cmd, mex.Leg):
            wps = [Waypoint(n, e, d, acc, cmd.speed_mps if i == 0 else None)
                   for i, (n, e, d, acc) in enumerate(cmd.points)]
            g.set_waypoints(wps, start=cmd.start)
            return
        g.set_speed(cmd.speed_mps)
        if isinstance(cmd, mex.HoldHere):
            g.hold()
            return
        try:
            g.loiter_at(*cmd.centre, radius_m=cmd.radius_m, clockwise=cmd.clockwise)
        except ConfigError as exc:  # tighter than the guidance can circle: its tightest circle instead
            events.append(f"loiter radius {cmd.radius_m:g} m: {exc}")
            g.loiter_at(*cmd.centre, radius_m=g.min_loiter_radius_m(), clockwise=cmd.clockwise)
