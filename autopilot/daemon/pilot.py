"""One control tick of the autopilot: modes, failsafes, guidance, controller, allocation. No I/O.

:class:`Pilot` is what the daemon's fixed-rate loop calls once per tick with what the edges
gathered (the latest valid nav sample and its age, the ground-station inputs) and the tick's time;
it returns the actuator commands to send and the status to report. It reads no clock and does no
I/O, so the same inputs give the same outputs, on a vehicle and in lock-step simulation alike.

Modes (``Mode``) and their transitions:

====================  ========================================================================
IDLE                  disarmed; actuators at zero. Arming needs a valid, fresh nav state.
HOLD                  armed; the reference loiters around where it is (entered on arming).
MISSION               flies the active mission item by item (mission.executor: waypoints,
                      holds, loiters, delays, jumps, RTL), or the configured reference scenario.
GUIDED                follows the streamed setpoints (MAVLink OFFBOARD).
RETURN / SURFACE      to the nearest rally point (else the origin) at the surface / straight up.
FAILSAFE              actuators at zero, armed, until the operator disarms or changes mode
                      once the cause has cleared.
====================  ========================================================================

Failsafes, each with its configured action (``zero``, ``surface``, ``hold``, ``return``;
``continue`` for the ground link), are checked every tick in every armed mode, a running failsafe
included. :data:`FAILSAFE_PRECEDENCE` orders them: one that trips while another runs replaces it
when it ranks higher, and is reported but does not act otherwise; two that trip in the same tick
end in the higher one. Highest first: nav state stale or missing; an unexpected error in the tick
(:meth:`Pilot.recover`); the controller refusing its input; an actuator fault (a DroneCAN ESC
silent or reporting errors); depth or pitch limit exceeded; geofence breached
(:meth:`Pilot.set_fence`); the controlled surfacing once nav is back after a nav loss; repeated
loop overruns; ground link lost; setpoint stream lost (GUIDED only). Every command that leaves
passes :func:`safe_commands`: finite and inside the actuator limits, whatever happened upstream.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

from autopilot.core.allocation import allocate
from autopilot.core.controller import AdaptiveController, ControllerGains, ControllerInputError
from autopilot.core.controller_kinds import make_controller
from autopilot.core.guidance import GuidanceSettings, Waypoint
from mission import executor as mex

from .config import DaemonConfig
from .guidance import HOLD, GoTo, Guidance, PositionTarget, VelocityTarget
from mission import fence as geofence
from mission import model as mission_model
from .navloss import BlindAscent, critical_speed, predict


#: Failsafe causes, lowest precedence first (see the module docstring; docs/guides/daemon.md has the
#: table of every pair). ``nav_back``: the ``nav_lost`` failsafe once nav has returned and the vehicle
#: surfaces under control; the limits, the fence and the chain's own failures then come first again.
FAILSAFE_PRECEDENCE = ("setpoint_lost", "gcs_lost", "overrun", "nav_back", "fence", "limit_exceeded",
                       "actuator_fault", "controller_error", "internal_error", "nav_lost")


class Mode(enum.Enum):
    IDLE = "IDLE"
    HOLD = "HOLD"
    MISSION = "MISSION"
    GUIDED = "GUIDED"
    RETURN = "RETURN"
    SURFACE = "SURFACE"
    FAILSAFE = "FAILSAFE"


ARMED_MODES = (Mode.HOLD, Mode.MISSION, Mode.GUIDED, Mode.RETURN, Mode.SURFACE, Mode.FAILSAFE)
ACTION_MODE = {"zero": Mode.FAILSAFE, "surface": Mode.SURFACE, "hold": Mode.HOLD, "return": Mode.RETURN}

# Fault bits (CAN status ``Faults``; same values as autopilot.links.can.protocol.FAULT_*).
FAULT_NAV_STALE = 0x0001
FAULT_ALLOCATION_SATURATED = 0x0004
FAULT_LOOP_OVERRUN = 0x0008
FAULT_CONTROLLER = 0x0100
FAULT_LIMIT = 0x0200
FAULT_GCS_LOST = 0x0400
FAULT_SETPOINT_LOST = 0x0800
FAULT_ACTUATOR = 0x1000  #: an actuator reports a fault or is silent (DroneCAN feedback)


@dataclass(frozen=True)
class GroundInputs:
    """What the ground link offers this tick (a snapshot; ``None`` = not available)."""

    mission_version: int = 0
    waypoints: tuple[Waypoint, ...] = ()
    setpoint: Any = None  #: autopilot.links.mavlink.server.Setpoint or None
    setpoint_age_s: float | None = None
    gcs_age_s: float | None = None
    #: the active mission compiled for the executor (mission.executor.MissionPlan); None: ``waypoints``
    plan: Any = None
    #: which actuator is faulty and how (e.g. "ESC 2 (bow_lateral) silent 0.62 s"), from the vehicle link
    actuator_fault: str | None = None


def with_mission_plan(inputs: GroundInputs, server) -> GroundInputs:
    """``inputs`` with the ground link's compiled mission plan (the executor flies it), if it has one."""
    plan = getattr(server, "mission_plan", None) if server is not None else None
    return replace(inputs, plan=plan()) if plan is not None else inputs


@dataclass(frozen=True)
class Request:
    """An operator request queued by the ground link: ``arm``, ``disarm``, ``mode`` or ``start``."""

    kind: str
    mode: Mode | None = None
    first_seq: int = 0


@dataclass
class TickOutput:
    thrusts: tuple[float, ...]
    fins: tuple[float, ...]
    tau: tuple[float, float, float]
    mode: Mode
    armed: bool
    faults: int
    failsafe: str | None
    events: list[str] = field(default_factory=list)  #: human-readable transitions, for the log
    reached: list[int] = field(default_factory=list)  #: mission seqs reached this tick
    current_seq: int | None = None
    reference: tuple[float, ...] | None = None
    nav_ok: bool = False  #: a fresh, valid nav state was used this tick
    progress: Any = None  #: mission.executor.Progress of the last mission flown (persisted by the ground link)


class Pilot:
    """Mode logic and the control chain for one vehicle. ``tick`` once per control period."""

    def __init__(self, config: DaemonConfig, params=None):
        self.config = config
        self.params = params
        self.dt = 1.0 / config.loop.rate_hz
        self.mode = Mode.IDLE
        self.armed = False
        self.failsafe: str | None = None  #: cause of the active failsafe
        self.controller: AdaptiveController | None = None
        #: the reference and the mission flown (guidance.py)
        self.guidance = Guidance(config.vehicle, self.dt, self._guidance_settings)
        self._progress: mex.Progress | None = None
        self._overruns_in_a_row = 0
        self._setpoint_seen: Any = None
        self._position_target: tuple[float, float, float] | None = None
        self._current_seq: int | None = None
        self._time = 0.0
        self._guided_since = 0.0
        self._n_thrusters = config.actuators.n_thrusters
        self._n_fins = config.actuators.n_fins
        self._last_state: tuple[float, ...] | None = None  #: the last nav state, dead-reckoned when it repeats
        self._last_seen: tuple[float, ...] | None = None
        self._last_tau = (0.0, 0.0, 0.0)
        # what the blind ascent needs, computed once (milliseconds: not inside the tick that loses nav)
        self._tau_capacity = config.actuators.capacity(0.0)
        self._ascent_critical_mps = critical_speed(config.vehicle, config.failsafe.ascent_pitch_rad)
        self._ascent: BlindAscent | None = None  #: the blind ascent after a nav loss (action ``ascend``)
        self._fence_list = None  #: the fence list last given to set_fence (rebuilt only when it changes)
        self._fence: geofence.Geofence | None = None
        self._fence_tripped = False  #: the fence failsafe ran and the vehicle has not been back inside since
        self._fence_reported = False  #: this breach was reported (once per time outside)
        self._nav_ok = False  #: this tick has a fresh, valid nav state
        self._nav_lost_over: str | None = None  #: the failsafe the last nav loss overrode
        self._rally: tuple = ()  #: the stored rally points (north, east, 0) a RETURN picks from

    # --- requests (validated by the ground link's vehicle adapter) ---------------------------------
    def apply(self, req: Request, state: Sequence[float] | None, inputs: GroundInputs, events: list[str]) -> None:
        if req.kind == "disarm":
            if self.armed:
                events.append(f"disarmed (was {self.mode.value})")
            self.armed, self.failsafe = False, None
            self._set_mode(Mode.IDLE, events)
        elif req.kind == "arm":
            if not self.armed and state is not None and inputs.actuator_fault is not None:
                events.append(f"arm refused: actuator fault: {inputs.actuator_fault}")
            elif not self.armed and state is not None:
                self.armed = True
                self._start_flight(state)
                events.append("armed")
                self._set_mode(Mode.HOLD, events)
        elif req.kind == "start" and self.armed and state is not None:
            self.failsafe = None
            self._enter_mission(state, inputs, req.first_seq, events)
        elif req.kind == "mode" and req.mode is not None and state is not None:
            if req.mode == Mode.IDLE:
                return self.apply(Request("disarm"), state, inputs, events)
            if not self.armed:
                return
            self.failsafe = None
            if req.mode == Mode.MISSION:
                self._enter_mission(state, inputs, None, events)
            else:
                self._enter(req.mode, state, events)

    # --- the tick ----------------------------------------------------------------------------------
    def tick(self, time_s: float, state: Sequence[float] | None, nav_age_s: float, inputs: GroundInputs,
             requests: Sequence[Request] = (), overrun: bool = False) -> TickOutput:
        """One control period at ``time_s`` [s] with the latest valid nav ``state`` (or None)."""
        events: list[str] = []
        self._time = time_s
        self._rally = inputs.plan.rally if inputs.plan is not None else ()  # before a request enters RETURN
        nav_ok = state is not None and nav_age_s <= self._param("FS_NAV_TMO", self.config.failsafe.nav_timeout_s)
        self._nav_ok = nav_ok
        for req in requests:
            self.apply(req, state if nav_ok else None, inputs, events)
        self._overruns_in_a_row = self._overruns_in_a_row + 1 if overrun else 0
        faults = 0 if nav_ok else FAULT_NAV_STALE
        self._dead_reckon(state)
        if nav_ok and self._ascent is not None and self.mode == Mode.FAILSAFE and self.failsafe == "nav_lost":
            if self._nav_lost_over == "internal_error":
                # the control chain itself failed before the nav did: the blind ascent goes on
                self.failsafe = "internal_error"
                events.append("nav back: the internal_error failsafe goes on")
            else:  # nav is back during a blind ascent: surface under control, with the real state
                self._ascent = None
                events.append("nav back: surfacing under control")
                self._enter(Mode.SURFACE, state, events)
        if self.armed:
            faults |= self._check_failsafes(state if nav_ok else None, inputs, events)
        reached: list[int] = []
        tau = (0.0, 0.0, 0.0)
        reference = None
        if self.armed and nav_ok and self.mode != Mode.FAILSAFE:
            self._follow_inputs(state, inputs, events)
            try:
                ref = self.guidance.reference()
                out = self.controller.step(state, ref, self.dt)
                tau = (out.tau_u, out.tau_q, out.tau_r)
                reference = ref.sd
            except ControllerInputError as exc:
                faults |= FAULT_CONTROLLER
                events.append(f"controller refused its input: {exc}")
                self._trigger("controller_error", self.config.failsafe.controller_error, state, events)
                tau = (0.0, 0.0, 0.0)
            else:  # the reference was taken: it moves on, and so does the mission
                reached = self._mission_progress(self.guidance.step(state, time_s), events)
        surge_mps = state[5] if state is not None else 0.0
        if self.armed and self.mode == Mode.FAILSAFE and self._ascent is not None:
            tau = self._ascent.step()
            surge_mps = self._ascent.predicted[5]
        self._last_tau = tau
        thrusts, fins, saturated = self._allocate(tau, surge_mps)
        if saturated:
            faults |= FAULT_ALLOCATION_SATURATED
        return TickOutput(thrusts, fins, tau, self.mode, self.armed, faults, self.failsafe, events, reached,
                          self._current_seq, reference, nav_ok, self._progress)

    def recover(self, time_s: float) -> TickOutput:
        """The output of a tick that raised an unexpected exception (the daemon calls it instead):
        a defined failsafe, whatever the failed tick left half done. Disarmed, nothing is driven.
        Armed, the failsafe ``internal_error`` runs the nav-loss action (``failsafe.nav_lost``): the
        blind ascent from the dead-reckoned state, or the actuators at zero. It calls neither the
        controller nor the guidance (either may be what failed), and it does not raise."""
        events: list[str] = []
        self._time = time_s
        tau = (0.0, 0.0, 0.0)
        thrusts, fins = (0.0,) * self._n_thrusters, (0.0,) * self._n_fins
        try:
            blind = self.failsafe == "nav_lost" and self.mode == Mode.FAILSAFE  # outranks it: goes on
            if self.armed and self.failsafe != "internal_error" and not blind:
                self.failsafe, self._fence_tripped = "internal_error", False
                events.append(f"failsafe internal_error: {self.config.failsafe.nav_lost}")
                self._set_mode(Mode.FAILSAFE, events)
                self._start_ascent(self.config.failsafe.nav_lost, events)
            if self.armed and self._ascent is not None:
                tau = self._ascent.step()
                res = allocate(self.config.actuators, tau, self._ascent.predicted[5])
                thrusts, fins = safe_commands(self.config.actuators, res.thrust, res.fin_angle)
        except Exception:  # noqa: BLE001 - the fallback of the fallback: nothing driven
            self._ascent, tau = None, (0.0, 0.0, 0.0)
            thrusts, fins = (0.0,) * self._n_thrusters, (0.0,) * self._n_fins
        self._last_tau = tau
        return TickOutput(thrusts, fins, tau, self.mode, self.armed, FAULT_CONTROLLER if self.armed else 0,
                          self.failsafe, events, [], self._current_seq, None, False, self._progress)

    # --- failsafes ---------------------------------------------------------------------------------
    def _check_failsafes(self, state, inputs: GroundInputs, events: list[str]) -> int:
        """``state`` is None when the nav state is stale or invalid."""
        fs = self.config.failsafe
        if state is None:
            # Without a nav state nothing can be steered: ``ascend`` (default) flies the blind
            # ascent from the last state (navloss.py: the plant has no buoyancy to float it up),
            # any other action puts the actuators at zero until nav returns and the operator acts.
            # Nav loss overrides a running failsafe: no other action can run without nav.
            if self.failsafe != "nav_lost" or self.mode != Mode.FAILSAFE:
                if self.failsafe == "nav_lost":  # lost again while surfacing on the nav that came back
                    self.failsafe = None
                self._nav_lost_over = self.failsafe  #: the failsafe the nav loss overrides (or None)
                self._trigger("nav_lost", fs.nav_lost, None, events)
                self._start_ascent(fs.nav_lost, events)
            guess = self._ascent.predicted if self._ascent is not None else self._last_state
            return FAULT_NAV_STALE | (self._check_fence(guess, events, act=False) if guess is not None else 0)
        faults = 0
        depth_max = self._param("LIM_DEPTH_MAX", self.config.limits.max_depth_m)
        pitch_max = self._param("LIM_PITCH_MAX", self.config.limits.max_pitch_rad)
        if state[2] > depth_max or abs(state[3]) > pitch_max:
            faults |= FAULT_LIMIT
            self._trigger("limit_exceeded", fs.limit_exceeded, state, events)
        faults |= self._check_fence(state, events)
        if self._overruns_in_a_row >= self.config.loop.overrun_limit:
            faults |= FAULT_LOOP_OVERRUN
            self._trigger("overrun", fs.overrun, state, events)
        if inputs.actuator_fault is not None:
            faults |= FAULT_ACTUATOR
            if self.failsafe is None:
                events.append(f"actuator fault: {inputs.actuator_fault}")
            self._trigger("actuator_fault", fs.actuator_fault, state, events)
        gcs_tmo = self._param("FS_GCS_TMO", fs.gcs_timeout_s)
        gcs_action = self._action("FS_GCS_ACTION", GCS_ACTIONS, fs.gcs_lost)
        if inputs.gcs_age_s is not None and inputs.gcs_age_s > gcs_tmo:
            faults |= FAULT_GCS_LOST
            if gcs_action != "continue":
                self._trigger("gcs_lost", gcs_action, state, events)
        sp_tmo = self._param("FS_SP_TMO", fs.setpoint_timeout_s)
        age = inputs.setpoint_age_s
        if age is None:  # no stream yet: count from entering GUIDED (the stream may start just after)
            age = self._time - self._guided_since
        if self.mode == Mode.GUIDED and age > sp_tmo:
            faults |= FAULT_SETPOINT_LOST
            self._trigger("setpoint_lost", self._action("FS_SP_ACTION", SP_ACTIONS, fs.setpoint_lost), state, events)
        return faults

    def set_fence(self, fence_list) -> None:
        """The fence the vehicle stores (a :class:`mission.model.Mission` of fence items; empty: none).
        Cheap when it is the same object as last time (the daemon passes it every tick). Its depth
        limit is LIM_DEPTH_MAX, checked above as ``limit_exceeded``; here only the zones count."""
        if fence_list is self._fence_list:
            return
        self._fence_list = fence_list
        try:
            g = geofence.from_mission(fence_list, mission_model.Origin(*self.config.origin))
        except mission_model.ValidationError:
            g = None  # a broken fence is refused at upload; never stored
        self._fence = None if g is None or g.empty else g

    def _check_fence(self, state, events: list[str], act: bool = True) -> int:
        """A breach (a current, a bad reference) runs ``failsafe.fence_action`` in this tick, over a
        running failsafe of lower precedence too (a fence holds in every mode). Once the operator
        takes over outside (a mode change clears the failsafe), the fence is waived until the vehicle
        is back inside: otherwise no command could bring it back. ``act`` False (the blind ascent,
        ``state`` the dead-reckoned one): reported only, nothing can be steered without nav."""
        why = self._fence.breach(state[0], state[1], state[2]) if self._fence is not None else None
        if why is None:
            self._fence_tripped = self._fence_reported = False
            return 0
        if not self._fence_reported:
            self._fence_reported = True
            events.append(f"fence breach: {why}" + ("" if act else " (dead-reckoned)"))
        if act and not self._fence_tripped and self.failsafe != "fence":
            self._trigger("fence", self._action("FS_FENCE_ACT", FENCE_ACTIONS, self.config.failsafe.fence_action),
                          state, events)
            self._fence_tripped = self.failsafe == "fence"
        return FAULT_LIMIT  # the CAN status has no fence bit: the fence is a limit

    def _rank(self, cause: str) -> int:
        if cause == "nav_lost" and self._nav_ok:
            cause = "nav_back"
        return FAILSAFE_PRECEDENCE.index(cause)

    def _trigger(self, cause: str, action: str, state, events: list[str]) -> None:
        """Enter the failsafe ``action`` for ``cause``, once; over a running failsafe only when ``cause``
        ranks higher (:data:`FAILSAFE_PRECEDENCE`): a running failsafe is not re-entered."""
        if self.failsafe is not None:
            if self._rank(cause) <= self._rank(self.failsafe):
                return
            events.append(f"failsafe {cause} overrides {self.failsafe}")
            self._fence_tripped = False  # overridden, not waived: the fence acts again once it may
        self.failsafe = cause
        mode = ACTION_MODE.get(action, Mode.FAILSAFE) if state is not None else Mode.FAILSAFE
        blind = " (no nav: blind ascent)" if action == "ascend" else " (no nav: actuators off)"
        events.append(f"failsafe {cause}: {action}" + ("" if state is not None else blind))
        if mode == Mode.FAILSAFE:
            self._set_mode(Mode.FAILSAFE, events)
        else:
            self._enter(mode, state, events)

    def _dead_reckon(self, state) -> None:
        """Keep the best guess of the present state: a new nav sample, or the last one carried forward
        with the model and the forces sent since (a frozen source repeats its sample until the nav
        timeout; the blind ascent must start from where the vehicle is, not where it was)."""
        if state is not None and tuple(state) != self._last_seen:
            self._last_seen = self._last_state = tuple(state)
        elif self._last_state is not None:
            # guarded (navloss.predict): a repeated sample under saturated forces for seconds drove
            # the prediction through 90 degrees of pitch and the model raised (issue 20, defect 1)
            self._last_state = predict(self.config.vehicle, self._last_state, self._last_tau, self.dt)

    def _start_ascent(self, action: str, events: list[str]) -> None:
        if action != "ascend" or self._last_state is None:
            self._ascent = None
            return
        pitch = min(self.config.failsafe.ascent_pitch_rad,
                    0.8 * self._param("LIM_PITCH_MAX", self.config.limits.max_pitch_rad))
        self._ascent = BlindAscent(self.config.vehicle, self._last_state, self.dt, pitch, self._tau_capacity,
                                   self._ascent_critical_mps)
        events.append(f"blind ascent at pitch {pitch:.2f} rad, {self._ascent.speed_mps:.2f} m/s")

    # --- modes -------------------------------------------------------------------------------------
    def _set_mode(self, mode: Mode, events: list[str]) -> None:
        if mode != self.mode:
            events.append(f"mode {self.mode.value} -> {mode.value}")
            self.mode = mode
        if mode != Mode.FAILSAFE:
            self._ascent = None

    def _start_flight(self, state: Sequence[float]) -> None:
        cfg = self.config
        self.controller = make_controller(cfg.controller_kind, cfg.vehicle, self._gains(), cfg.estimate_factor,
                                          current_compensation=cfg.current_compensation,
                                          actuators=cfg.actuators if cfg.actuator_aware else None)
        self.guidance.start(state)

    def _enter(self, mode: Mode, state: Sequence[float], events: list[str]) -> None:
        target = None
        if mode in (Mode.HOLD, Mode.GUIDED):
            target = HOLD
        elif mode == Mode.RETURN:  # where the mission's RTL item goes too
            home = mex.return_point(self._rally, state)
            events.append(f"return to {home[0]:.0f} N {home[1]:.0f} E")
            target = GoTo(home, self.config.acceptance_radius_m)
        elif mode == Mode.SURFACE:
            target = GoTo((state[0], state[1], 0.0), self.config.acceptance_radius_m)
        self.guidance.set_target(target, state)
        if mode == Mode.GUIDED:
            self._setpoint_seen = self._position_target = None
            self._guided_since = self._time
        self._set_mode(mode, events)

    def _enter_mission(self, state, inputs: GroundInputs, first_seq: int | None, events: list[str]) -> None:
        """Fly the mission from item ``first_seq`` (None: where the ground link says a resume starts)."""
        if self.config.reference_scenario is not None:
            from autopilot.world.scenarios import get_scenario

            self.guidance.set_reference(get_scenario(self.config.reference_scenario).make_reference(max_step=self.dt))
            self._set_mode(Mode.MISSION, events)
            events.append("mission started: reference scenario")
            return
        plan = self.guidance.set_plan(inputs.plan, first_seq, state, inputs.waypoints)
        self._current_seq = self.guidance.current_seq
        self._set_mode(Mode.MISSION, events)
        events.append(f"mission started at item {self._current_seq} ({len(plan.steps)} items)")

    def _follow_inputs(self, state, inputs: GroundInputs, events: list[str]) -> None:
        sp = inputs.setpoint
        if self.mode != Mode.GUIDED or sp is None or sp is self._setpoint_seen:
            return
        self._setpoint_seen = sp
        target = None
        if sp.north_m is not None and sp.east_m is not None:
            depth = sp.depth_m if sp.depth_m is not None else state[2]
            # a 20 Hz stream repeats the target: only a new one restarts the leg
            if self._position_target != (sp.north_m, sp.east_m, depth):
                self._position_target = (sp.north_m, sp.east_m, depth)
                approach = self._param("GUI_APPR_DIST", self.config.guidance.approach_distance_m)
                target = PositionTarget(sp.north_m, sp.east_m, depth, self.config.acceptance_radius_m, approach)
        elif sp.vn_mps is not None and sp.ve_mps is not None:
            target = VelocityTarget(sp.vn_mps, sp.ve_mps, sp.vd_mps or 0.0, sp.yaw_rad)
        elif sp.yaw_rad is not None:
            speed = self._param("GUI_CRUISE_SPD", self.config.guidance.cruise_speed_mps)
            target = VelocityTarget(speed * math.cos(sp.yaw_rad), speed * math.sin(sp.yaw_rad), 0.0, sp.yaw_rad)
        if target is not None:
            self.guidance.set_target(target, state)

    def _mission_progress(self, step, events: list[str]) -> list[int]:
        """The items reached by this tick's :class:`~autopilot.daemon.guidance.MissionStep` (None: no
        mission flown); the current item and the progress for the ground link; HOLD at the end."""
        if step is None or self.mode != Mode.MISSION:
            return []
        events.extend(step.events)
        self._current_seq = step.current_seq
        self._progress = step.progress
        if step.finished:
            events.append("mission complete: holding")
            self._set_mode(Mode.HOLD, events)
        return step.reached

    # --- helpers -----------------------------------------------------------------------------------
    def _allocate(self, tau, u: float) -> tuple[tuple[float, ...], tuple[float, ...], bool]:
        """Actuator commands for ``tau`` at surge speed ``u`` [m/s] (fin forces scale with it)."""
        if tau == (0.0, 0.0, 0.0):
            return (0.0,) * self._n_thrusters, (0.0,) * self._n_fins, False
        res = self.controller.allocation_for(self.config.actuators, tau, u) if self.controller is not None else None
        if res is None:
            res = allocate(self.config.actuators, tau, u)
        thrusts, fins = safe_commands(self.config.actuators, res.thrust, res.fin_angle)
        return thrusts, fins, res.saturated

    def _action(self, name: str, codes: dict[str, int], configured: str) -> str:
        """A failsafe action from its MAVLink parameter, where the parameter can express it."""
        if configured not in codes or self.params is None:
            return configured
        by_code = {v: k for k, v in codes.items()}
        return by_code.get(int(self._param(name, codes[configured])), configured)

    def _param(self, name: str, default: float) -> float:
        if self.params is None:
            return default
        try:
            return float(self.params.get(name))
        except Exception:  # noqa: BLE001 - a table without this parameter: the config value holds
            return default

    def _gains(self) -> ControllerGains:
        g = self.config.gains.to_dict()
        for key, name in GAIN_PARAMS.items():
            g[key] = self._param(name, g[key])
        return ControllerGains(**g)

    def _guidance_settings(self) -> GuidanceSettings:
        s = self.config.guidance
        return GuidanceSettings(
            cruise_speed_mps=self._param("GUI_CRUISE_SPD", s.cruise_speed_mps), min_speed_mps=s.min_speed_mps,
            lookahead_m=self._param("GUI_LOOKAHEAD", s.lookahead_m), k_psi=s.k_psi,
            r_max_radps=self._param("GUI_R_MAX", s.r_max_radps),
            theta_max_rad=self._param("GUI_THETA_MAX", s.theta_max_rad), loiter_radius_m=s.loiter_radius_m,
            turn_radius_m=s.turn_radius_m,
        )


#: Encodings of the FS_SP_ACTION / FS_GCS_ACTION / FS_FENCE_ACT parameters (autopilot/parameters.py).
SP_ACTIONS = {"hold": 0, "surface": 1, "return": 2}
GCS_ACTIONS = {"continue": 0, "surface": 1, "return": 2}
FENCE_ACTIONS = {"hold": 0, "surface": 1, "return": 2, "zero": 3}

GAIN_PARAMS = {"d0": "CTL_D0", "d1": "CTL_D1", "d2": "CTL_D2", "c1": "CTL_C1", "c2": "CTL_C2",
               "rho_u": "CTL_RHO_U", "rho_q": "CTL_RHO_Q", "rho_r": "CTL_RHO_R", "gamma_a": "CTL_GAMMA_A"}


def safe_commands(layout, thrusts: Sequence[float], fins: Sequence[float]):
    """Clip every command into its actuator's limits; anything non-finite becomes zero."""
    out_t = tuple(_clip(v, t.min_thrust, t.max_thrust) for v, t in zip(thrusts, layout.thrusters))
    out_f = tuple(_clip(v, -f.max_angle, f.max_angle) for v, f in zip(fins, layout.fins))
    return out_t, out_f


def _clip(v: float, lo: float, hi: float) -> float:
    if not math.isfinite(v):
        return 0.0
    return lo if v < lo else (hi if v > hi else float(v))
