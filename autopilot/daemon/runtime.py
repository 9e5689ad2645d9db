"""The daemon: wires the links to the pilot and runs the fixed-rate loop.

One iteration (``Daemon.iterate``): drain the CAN link (non-blocking), take the ground snapshot and
the queued operator requests, run one :class:`~autopilot.daemon.pilot.Pilot` tick, send the
actuator commands (echoing the nav tick), and at the telemetry rate the status group; publish the
result for MAVLink. Two clocks:

* ``wall``: :class:`~autopilot.daemon.timing.DeadlineScheduler` on the monotonic clock; nav age is
  measured from reception.
* ``lockstep``: the loop runs once per nav group the simulator sends; time is ``tick * period``
  (the simulator's tick), nav age is that time minus the sample's time of validity. Nothing reads
  the wall clock for control.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import replace

from autopilot.links.mavlink.vehicle import LoopStats as MavLoopStats

from .config import DaemonConfig
from .ground import DaemonVehicle, GroundReader
from .pilot import FAULT_ALLOCATION_SATURATED, Mode, Pilot, with_mission_plan
from .timing import DeadlineScheduler, LoopStats, apply_realtime_settings, describe_overrun, percentile

log = logging.getLogger("autopilot")

from autopilot.links.can.protocol import NAV_ALL_VALID  # noqa: E402

MAV_SEVERITY_CRITICAL = 2  #: MAVLink MAV_SEVERITY_CRITICAL (the ground link's STATUSTEXT severity)


class Daemon:
    """The autopilot process core. ``link``: a :class:`~autopilot.links.can.link.VehicleLink`;
    ``server``: a started :class:`~autopilot.links.mavlink.server.MavlinkServer` or None."""

    def __init__(self, config: DaemonConfig, link, server=None, vehicle: DaemonVehicle | None = None, params=None,
                 flight_log=None, mcap_log=None):
        self.config = config
        self.link = link
        self.server = server
        self.vehicle = vehicle or DaemonVehicle()
        self.pilot = Pilot(config, params if params is not None else getattr(server, "params", None))
        self.period = 1.0 / config.loop.rate_hz
        self.stats = LoopStats()
        self.stop_event = threading.Event()
        self._status_every = max(1, int(round(config.loop.rate_hz / config.loop.telemetry_rate_hz)))
        self._iterations = 0
        self._last_seq: int | None = None
        self._last_progress = None  #: the executor progress last handed to the ground link
        self._last_tick: int | None = None
        self._last_cmd = None
        self.last_output = None
        self._ground = GroundReader(server)
        self._bus_errors_logged = 0
        self._actuator_telemetry = getattr(link, "actuator_telemetry", None)  #: DroneCAN feedback
        feedback = self._actuator_telemetry is not None
        self.flight_log = (FlightLog(flight_log, config.actuators.n_thrusters if feedback else 0,
                                     config.actuators.n_fins if feedback else 0) if flight_log else None)
        self.mcap_log = mcap_log  #: a started :class:`~autopilot.logs.mcap_live.LiveMcap` (open_mcap_log) or None
        self.mcap_enqueue_s: collections.deque[float] = collections.deque(maxlen=self.stats.exec_s.maxlen)
        self._rejections = RejectionRate(NAV_REJECT_WINDOW_S)
        self._corrupt_reported = False
        self._actuator_fault = getattr(link, "actuator_fault", None)
        self.crashes = 0  #: unexpected exceptions caught in the loop (each reported: _report_crash)
        self._crash_keys: set[tuple] = set()

    # --- one iteration -------------------------------------------------------------------------------
    def iterate(self, now_s: float, overrun: bool = False, lockstep: bool = False) -> None:
        self._report_bus_errors()
        nav = self.link.latest_nav()
        if lockstep:
            age = math.inf if nav is None else now_s - nav.time_of_validity_s
        else:
            age = self.link.nav_age_s(now_s)
        state = None
        if nav is not None and nav.nav_status == NAV_ALL_VALID:
            state = nav.state
        elif nav is not None:
            age = math.inf  # the nav computer says its solution is not valid
        if self._nav_corrupt(now_s):
            age = math.inf  # valid groups still come, but too many are rejected: the source is failing
        if self.server is not None:  # the stored fence: a new object only when one is accepted
            self.pilot.set_fence(self.server.fence())
        requests = self.vehicle.take_requests()  # before the plan: a start's plan is set before its request
        out = self._pilot_tick(now_s, state, age, requests, overrun)
        tick = nav.tick if nav is not None else 0
        # enable: the actuators are driven (a blind ascent drives them in FAILSAFE too)
        controlling = out.armed and (out.mode != Mode.FAILSAFE or any(out.tau))
        self._last_cmd = (out.thrusts, out.fins,
                          dict(enable=controlling, saturated=bool(out.faults & FAULT_ALLOCATION_SATURATED),
                               failsafe=out.failsafe is not None))
        self.link.send_commands(tick, out.thrusts, out.fins, **self._last_cmd[2])
        self._iterations += 1
        status_tick = self._iterations % self._status_every == 0
        feedback = self._actuator_telemetry() if status_tick and self._actuator_telemetry is not None else None
        if self.flight_log is not None:
            self.flight_log.write(tick, now_s, out, self.pilot.controller, feedback)
        if self.mcap_log is not None:
            self._log_mcap(tick, now_s, nav, out, feedback)
        if status_tick:
            s = self.stats
            self.link.send_status(mode=out.mode.value, armed=out.armed, faults=out.faults,
                                  nav_age_s=age, overruns=s.overruns, loop_count=self._iterations,
                                  exec_time_s=s.exec_s[-1] if s.exec_s else 0.0, exec_time_max_s=s.exec_max_s)
        for event in out.events:
            log.info("%s", event)
            if self.server is not None:
                self.server.statustext(event[:50])
        if self.server is not None:
            for seq in out.reached:
                self.server.item_reached(seq)
            if out.current_seq is not None and out.current_seq != self._last_seq:
                self.server.set_current(out.current_seq)
            self._last_seq = out.current_seq
            if out.progress is not None and out.progress != self._last_progress:
                self.server.set_progress(out.progress)  # persisted with the mission: a restart resumes
            self._last_progress = out.progress
        self.vehicle.publish(nav.state if nav is not None else None, out.mode, out.armed, out.nav_ok,
                             out.failsafe is not None,
                             MavLoopStats(self.config.loop.rate_hz, self.stats.overruns, self.stats.exec_max_s,
                                          (self.stats.exec_s[-1] / self.period) if self.stats.exec_s else 0.0),
                             escs=feedback.escs if feedback is not None else None)
        self.last_output = out

    def guarded_iterate(self, now_s: float, overrun: bool = False, lockstep: bool = False) -> None:
        """``iterate``; an unexpected exception outside the pilot's tick (a log, a link) is reported and
        the pilot's failsafe output is sent: the loop and the MAVLink threads go on."""
        try:
            self.iterate(now_s, overrun, lockstep)
        except Exception as exc:  # noqa: BLE001 - reported; the vehicle is put in a failsafe
            self._report_crash("loop", exc)
            try:
                out = self.pilot.recover(now_s)
                nav = self.link.latest_nav()
                self.link.send_commands(nav.tick if nav is not None else 0, out.thrusts, out.fins,
                                        enable=out.armed and any(out.tau), failsafe=out.failsafe is not None)
            except Exception as again:  # noqa: BLE001 - the link itself fails: the next tick retries
                self._report_crash("failsafe output", again)

    def _pilot_tick(self, now_s: float, state, age: float, requests, overrun: bool):
        """``Pilot.tick``, or after an unexpected exception in it ``Pilot.recover`` (a defined failsafe):
        an autopilot must not die from what it computes (issue 20, defect 1)."""
        try:
            inputs = with_mission_plan(self._ground.read(), self.server)
            if self._actuator_fault is not None:  # DroneCAN feedback: an ESC silent or reporting errors
                inputs = replace(inputs, actuator_fault=self._actuator_fault(now_s))
            return self.pilot.tick(now_s, state, age, inputs, requests, overrun)
        except Exception as exc:  # noqa: BLE001 - reported, and the vehicle is put in a failsafe
            self._report_crash("control tick", exc)
            return self.pilot.recover(now_s)

    def _report_crash(self, where: str, exc: Exception) -> None:
        """The traceback once per distinct failure (type and place), then a count at 10, 100, ...;
        each distinct failure as one CRITICAL STATUSTEXT to the ground stations."""
        self.crashes += 1
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        key = (where, type(exc).__name__, tb.tb_frame.f_code.co_filename if tb else "", tb.tb_lineno if tb else 0)
        if key not in self._crash_keys:
            self._crash_keys.add(key)
            log.critical("unexpected error in the %s (the loop goes on, in a failsafe)", where, exc_info=exc)
            if self.server is not None:
                self.server.statustext(f"CRASH in {where}: {type(exc).__name__}; failsafe"[:50],
                                       MAV_SEVERITY_CRITICAL)
        elif self.crashes in (10, 100, 1000) or self.crashes % 10000 == 0:
            log.critical("unexpected errors in the loop: %d so far (last: %s: %s)", self.crashes,
                         type(exc).__name__, exc)

    def _log_mcap(self, tick: int, now_s: float, nav, out, feedback=None) -> None:
        """Hand this tick to the MCAP writer thread (a tuple and a deque append; timed, it is the
        log's whole cost to the tick). The estimates go as one copy of the 22, split per channel
        (``estimate_lists``). Loop timing is the previous tick's: this one is not over."""
        start = time.perf_counter()
        s, ctl = self.stats, self.pilot.controller
        self.mcap_log.put((now_s, tick, out.mode.value, out.armed, out.failsafe, out.faults,
                           nav.state if nav is not None else None, out.reference, out.tau, out.thrusts, out.fins,
                           (ctl.nominal, *ctl.estimate_lists()) if ctl is not None and out.reference is not None
                           else None,
                           out.events, s.exec_s[-1] if s.exec_s else 0.0, s.jitter_s[-1] if s.jitter_s else 0.0,
                           self.mcap_enqueue_s[-1] if self.mcap_enqueue_s else 0.0, s.overruns)
                          + ((feedback,) if feedback is not None else ()))
        self.mcap_enqueue_s.append(time.perf_counter() - start)

    def mcap_summary(self) -> dict[str, float | int]:
        """The MCAP hand-over's cost per tick (median, max [us]) and the samples dropped; {} without a log."""
        if self.mcap_log is None:
            return {}
        e = self.mcap_enqueue_s
        return {"mcap_enqueue_us_median": percentile(e, 50) * 1e6 if e else 0.0,
                "mcap_enqueue_us_max": max(e) * 1e6 if e else 0.0, "mcap_dropped": self.mcap_log.dropped}

    def _nav_corrupt(self, now_s: float) -> bool:
        """More rejected nav groups per second than ``failsafe.nav_reject_rate_hz`` over the window."""
        rate = self._rejections.update(now_s, self.link.stats.rejected)
        corrupt = rate > self.config.failsafe.nav_reject_rate_hz
        if corrupt != self._corrupt_reported:
            self._corrupt_reported = corrupt
            text = (f"nav rejected at {rate:.0f}/s: nav lost" if corrupt else "nav rejections back below the limit")
            log.warning("%s", text)
            if self.server is not None:
                self.server.statustext(text[:50])
        return corrupt

    def _report_bus_errors(self) -> None:
        """Log a failing bus (the socketcand server gone, an interface down) at 1, 10, 100, ... failures."""
        n = self.link.stats.bus_errors
        if n and n >= 10 * self._bus_errors_logged:
            log.warning("CAN bus receive failed (%d times so far): nav ages until the bus returns", n)
            self._bus_errors_logged = n

    # --- loops ---------------------------------------------------------------------------------------
    def run_wall(self) -> None:
        for problem in apply_realtime_settings(self.config.loop.realtime_priority, self.config.loop.cpu_affinity):
            log.warning("%s; running with default scheduling", problem)
        sched = DeadlineScheduler(self.period)
        overrun = False
        while not self.stop_event.is_set():
            _, jitter = sched.wait()
            start = time.monotonic()
            self.link.poll(start)
            self.guarded_iterate(start, overrun)
            exec_s = time.monotonic() - start
            overrun = sched.finish()
            self.stats.record(jitter, exec_s, overrun)
            if overrun:
                log.warning("%s", describe_overrun(jitter, exec_s, self.period))

    def run_lockstep(self, idle_timeout_s: float = 0.5) -> None:
        """Run one iteration per nav group received; wait (bounded) for the next one.

        With ``loop.lockstep_spin_s > 0`` it first polls without sleeping for up to that long (wall
        time), while that pays (:class:`~autopilot.daemon.lockstep_wait.AdaptiveSpin`: the nav came
        inside the window and the CPU was ours meanwhile; otherwise it blocks at once for a while):
        waking from ``select`` costs tens of microseconds per tick on a VM, a tenth of a lock-step
        tick, but spinning on contended CPUs starves the simulator. The wait only decides how the
        daemon waits, never what it computes."""
        from .lockstep_wait import AdaptiveSpin

        self.lockstep_wait = policy = AdaptiveSpin(self.config.loop.lockstep_spin_s)
        while not self.stop_event.is_set():
            before = self.link.latest_nav()
            taken = 0
            spin_s = policy.spin_s()
            wall0, cpu0 = time.monotonic(), time.thread_time()
            if spin_s > 0:
                spin_until = wall0 + spin_s
                while not taken and time.monotonic() < spin_until and not self.stop_event.is_set():
                    taken = self.link.poll(0.0)
            if not taken:
                taken = self.link.poll(0.0, timeout_s=idle_timeout_s)
            policy.record(time.monotonic() - wall0, time.thread_time() - cpu0, bool(taken))
            nav = self.link.latest_nav()
            if not taken or nav is None or nav is before:
                continue
            if nav.tick == self._last_tick and self._last_cmd is not None:
                # The simulator repeated a tick (it resends when an answer is slow): answer it again,
                # do not run the period twice, so the run stays deterministic.
                self.link.send_commands(nav.tick, self._last_cmd[0], self._last_cmd[1], **self._last_cmd[2])
                continue
            self._last_tick = nav.tick
            start = time.monotonic()
            self.guarded_iterate(nav.tick * self.period, lockstep=True)
            self.stats.record(0.0, time.monotonic() - start, False)
        log.info("lock-step waits: %s", policy.summary())  # how often it spun (uncontended) or blocked

    def run(self) -> None:
        if self.config.loop.clock == "lockstep":
            self.run_lockstep()
        else:
            self.run_wall()

    def shutdown(self) -> None:
        """Zero commands out, then close the links (SIGTERM / SIGINT path)."""
        self.stop_event.set()
        nav = self.link.latest_nav()
        try:
            n_t, n_f = self.config.actuators.n_thrusters, self.config.actuators.n_fins
            self.link.send_commands(nav.tick if nav else 0, (0.0,) * n_t, (0.0,) * n_f, enable=False)
            self.link.send_status(mode="IDLE", armed=False, faults=0)
        except Exception as exc:  # noqa: BLE001 - the bus may already be gone; still close the rest
            log.warning("could not send the final zero commands: %s", exc)
        if self.flight_log is not None:
            self.flight_log.close()
        if self.mcap_log is not None:
            counts = self.mcap_log.close()
            log.info("MCAP log %s: %d messages, %d samples dropped", self.mcap_log.path, sum(counts.values()),
                     self.mcap_log.dropped)
        log.info("shut down: zero commands sent; loop %s", self.stats.summary_ms())


NAV_REJECT_WINDOW_S = 2.0  #: window of the nav rejection rate [s]


def open_mcap_log(path, config: DaemonConfig):
    """The live MCAP log at ``path`` (None: no log); its log times are wall-clock dates of the
    daemon's clock (the monotonic clock, or lock-step time from the start)."""
    from autopilot.logs.mcap_live import LiveMcap

    if path is None:
        return None

    offset_ns = time.time_ns() - (time.monotonic_ns() if config.loop.clock == "wall" else 0)
    dronecan = config.can.get("actuator_protocol") == "dronecan"  # its feedback has topics of its own
    a = config.actuators
    return LiveMcap(path, a.n_thrusters, a.n_fins, offset_ns, n_escs=a.n_thrusters if dronecan else 0,
                    n_servos=a.n_fins if dronecan else 0)


class RejectionRate:
    """Rejections per second over the last ``window_s`` of a cumulative count (no clock: the caller's
    time, so lock step stays deterministic)."""

    def __init__(self, window_s: float):
        self.window_s = window_s
        self._samples: collections.deque[tuple[float, int]] = collections.deque()

    def update(self, now_s: float, total: int) -> float:
        self._samples.append((now_s, total))
        while len(self._samples) > 1 and self._samples[0][0] < now_s - self.window_s:
            self._samples.popleft()
        return (total - self._samples[0][1]) / self.window_s


class FlightLog:
    """Per-tick CSV of what the autopilot decided: tick, time, mode, reference, demanded forces."""

    COLUMNS = ["tick", "t", "mode", "armed", "failsafe", "faults",
               *(f"{n}_d" for n in ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")),
               "tau_u", "tau_q", "tau_r", "estimate_ratio_min", "estimate_ratio_max"]

    def __init__(self, path, n_escs: int = 0, n_servos: int = 0):
        """``n_escs`` / ``n_servos``: DroneCAN feedback columns (``rpm_<i>`` ... ``online_<i>``,
        ``servo_position_<j>`` ... ``servo_online_<j>``), filled at the telemetry rate, empty between."""
        from autopilot.logs.mcap_live import ESC_FIELDS, SERVO_FIELDS

        self._feedback_columns = ([f"{f}_{i}" for i in range(n_escs) for f in ESC_FIELDS]
                                  + [f"{f}_{j}" for j in range(n_servos) for f in SERVO_FIELDS])
        self._fh = open(path, "w", encoding="utf-8", buffering=1 << 16)
        self._fh.write(",".join(self.COLUMNS + self._feedback_columns) + "\n")

    def write(self, tick: int, t: float, out, controller=None, feedback=None) -> None:
        ref = out.reference if out.reference is not None else ("",) * 10
        est = ("", "")
        if out.reference is not None and controller is not None:  # logging only: not on the control path
            ratios = controller.estimate_ratios()
            est = (repr(min(ratios)), repr(max(ratios)))
        row = (tick, repr(t), out.mode.value, int(out.armed), out.failsafe or "", out.faults,
               *(repr(v) if v != "" else "" for v in ref), *(repr(v) for v in out.tau), *est)
        if self._feedback_columns:
            from autopilot.logs.mcap_live import esc_values, servo_values

            values = {**esc_values(feedback.escs), **servo_values(feedback.servos)} if feedback is not None else {}
            row += tuple("" if values.get(c) is None else int(values[c]) if isinstance(values[c], bool)
                         else values[c] for c in self._feedback_columns)
        self._fh.write(",".join(str(v) for v in row) + "\n")

    def close(self) -> None:
        self._fh.close()

