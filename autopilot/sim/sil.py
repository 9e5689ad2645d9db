"""Software in the loop: the unmodified daemon flown against the plant FMU over a CAN bus.

``auv-sim run --loop daemon [--scenario NAME | --mission FILE] [--realtime] [--fault ...]``:

1. a CAN bus: the loopback socketcand hub (default) or a real one (``--can-interface socketcan
   --can-channel vcan0``);
2. the daemon, as a separate process: ``auv-autopilot --config <generated>`` (lock-step clock unless
   ``--realtime``), MAVLink on a free UDP port of 127.0.0.1, its state in ``OUT/state``;
3. the bridge (this process): steps ``plant.fmu`` with fmpy, publishes the plant state as nav frame
   groups, applies the actuator commands it receives through the actuator layout as the FMU's
   inputs. Lock step: tick ``k`` is sent, the bridge waits for the commands echoing ``k``, steps
   the plant by one control period, and so on; the run is deterministic.
4. the mission (``--mission``) is uploaded with ``auv-mission upload`` and started with
   ``auv-mission start --arm``, over MAVLink, as a user would; a scenario is started the same way
   (the daemon flies the scenario's reference instead of a waypoint list).

Faults (``--fault KIND@T[:D]``, times in simulation seconds): ``stale_nav`` (the nav source freezes:
same sample, old time of validity), ``delay_nav`` (nav samples D s old), ``invalid_nav`` (the nav
source flags its solution invalid), ``corrupt_nav`` (bad checksums), ``bad_pitch`` (a nav glitch at
the pitch singularity, which the controller must refuse), ``cut_gcs`` (the ground station stops
sending heartbeats). Over D seconds (default: one control period).

The ocean and the navigation as in-process (``--current``, ``--nav-noise``, ``--nav-seed``): the
bridge gives the FMU the same current input and sends the daemon the navigation solution of
:mod:`autopilot.sim.navigation_errors` with the same seed, so an in-process run with actuator
limits on (the daemon always allocates) sees the same errors; the faults act on top of them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from autopilot.core.allocation import achieved_tau, default_layout
from autopilot.core.controller import ControllerGains
from autopilot.core.params import STATE_NAMES, ConfigError
from autopilot.daemon.lockstep_wait import AdaptiveSpin

#: How long the bridge and the lock-step daemon may poll without sleeping before they block [s]: in
#: lock step the answer comes within a millisecond, and a wake-up from select costs tens of us
#: on a VM. 0 on one CPU (User-Mode Linux), where spinning only delays the other side; on
#: contended CPUs both back off to blocking (:class:`~autopilot.daemon.lockstep_wait.AdaptiveSpin`).
LOCKSTEP_SPIN_S = 0.002 if len(os.sched_getaffinity(0)) > 1 else 0.0

FAULT_KINDS = ("stale_nav", "delay_nav", "invalid_nav", "corrupt_nav", "bad_pitch", "cut_gcs")


@dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    duration_s: float

    @classmethod
    def parse(cls, text: str) -> "Fault":
        try:
            kind, _, when = text.partition("@")
            start, _, dur = when.partition(":")
            f = cls(kind, float(start), float(dur) if dur else 0.0)
        except ValueError:
            raise ConfigError(f"--fault {text!r}: expected KIND@T[:D], e.g. stale_nav@30:2") from None
        if f.kind not in FAULT_KINDS:
            raise ConfigError(f"--fault {text!r}: unknown kind (one of {', '.join(FAULT_KINDS)})")
        if not (f.start_s >= 0 and f.duration_s >= 0):
            raise ConfigError(f"--fault {text!r}: times must be >= 0")
        return f

    def active(self, t: float, dt: float) -> bool:
        return self.start_s <= t < self.start_s + max(self.duration_s, dt)


@dataclass
class SilResult:
    summary: dict
    rows: list = field(default_factory=list)  #: per flight tick: (tick, t, state, cmd flags)
    ok: bool = True
    #: lock step: medians over the flight ticks [ms] of ``tick_ms`` (one whole tick, wall time),
    #: ``wait_ms`` (nav sent -> commands back: transport + the daemon) and ``bridge_ms`` (the rest:
    #: plant step, nav encoding, command decoding, logging); ``spun_fraction``: the bridge's waits
    #: that polled before blocking (the rest blocked at once: the CPUs were contended)
    timing: dict = field(default_factory=dict)


def sil_vehicle(ref):
    """The vehicle file of ``run_sil(vehicle=...)``, which the daemon loads too (its layout, gains,
    guidance, limits; the reference scenario flies as the daemon knows it). Its plant
    actuators (fins, thrust limit, buoyancy) are not flown in the loop yet: the bridge would need
    to hand the fin commands to the FMU (issue 23, the REMUS missions in SIL)."""
    from autopilot.vehicle_files import load_vehicle

    vehicle = load_vehicle(ref)
    if vehicle.has_plant_actuators:
        raise ConfigError(f"--vehicle {ref}: its plant has fins, a thrust limit or net buoyancy, which --loop daemon "
                          "does not fly yet (in-process does)")
    return vehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def daemon_command() -> list[str]:
    """The console script a vehicle runs, from this interpreter's environment."""
    exe = Path(sys.executable).with_name("auv-autopilot")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "autopilot"]


def mission_command() -> list[str]:
    exe = Path(sys.executable).with_name("auv-mission")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "mission.cli"]


def run_sil(scenario=None, mission=None, out: Path = Path("runs/sil"), controller="saturated", rate_hz=100.0,
            duration=None, estimate_factor=None, realtime=False, can_interface=None, can_channel="vcan0",
            faults=(), overrides=None, plot=True, progress=None, mission_timeout_s=None,
            daemon_args=(), hub_mode="bridge", lockstep_spin_s=None, current=None, nav_errors=None,
            thrusters=None, gcs_url=None, true_plant=None, initial_state=None,
            stop_at_mission_end=True, can_protocol="dbc", vehicle=None) -> SilResult:
    """Fly ``scenario`` (named reference) or ``mission`` (file) with the daemon; write OUT/ files.

    ``hub_mode``: ``bridge`` (the bridge hosts the loopback hub) or ``process`` (``auv-can-hub``
    as its own process); ``lockstep_spin_s``: how long the bridge and the daemon poll before they
    block [s] (default :data:`LOCKSTEP_SPIN_S`); ``current`` (an :class:`autopilot.sim.ocean.Current`)
    overrides the scenario's; ``nav_errors``: what the daemon is told instead of the true state
    (:class:`autopilot.sim.navigation_errors.NavigationErrors`, or None); ``thrusters``: the plant
    FMU's thruster dynamics (:class:`plant_fmu.plant.ThrusterDynamics`, or None: none); ``gcs_url``:
    a ground station of the user's the vehicle's MAVLink is forwarded to (:mod:`autopilot.sim.sil_gcs`);
    ``true_plant`` (:class:`~autopilot.core.params.VehicleParams`) and ``initial_state`` replace the
    scenario's plant FMU parameters and start (a campaign's sampled run, :mod:`autopilot.campaign.sil_sample`);
    ``stop_at_mission_end``: a mission run ends when the mission completes (False: it flies ``duration``);
    ``can_protocol``: the daemon's actuators on the DBC command frames (``dbc``) or on DroneCAN
    (``dronecan``: the bridge plays the ESC/servo node, :mod:`autopilot.sim.sil_dronecan`)."""
    spin_s = LOCKSTEP_SPIN_S if lockstep_spin_s is None else float(lockstep_spin_s)
    from autopilot.sim.scenarios import SCENARIOS, get_scenario

    out = Path(out)
    if out.exists():
        shutil.rmtree(out / "state", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    if mission is not None:
        base = SCENARIOS["box_mission"]
        sc, sc_name, state0, plant_params = base, Path(mission).stem, (0.0,) * 10, base.plant
        nominal, T = base.nominal, duration or mission_run_limit_s(mission, base.nominal)
        ef = estimate_factor or base.estimate_factor
        reference_scenario = None
    else:
        sc = get_scenario(scenario or "paper")
        if sc.reference_kind == "waypoints":
            raise ConfigError("--loop daemon flies waypoint missions from --mission FILE; "
                              "use a reference scenario (paper, line, helix, ...) with --scenario")
        sc_name, state0, plant_params, nominal = sc.name, sc.vehicle_initial_state, sc.plant, sc.nominal
        # a scenario file: the daemon loads the same file (by absolute path) for its reference
        reference_scenario = sc.name if (scenario or "paper") in SCENARIOS else str(Path(scenario).resolve())
        T, ef = duration or sc.duration_s, estimate_factor or sc.estimate_factor
        current = sc.current if current is None else current
    gains = ControllerGains()
    if vehicle is not None:  # the daemon loads the same file; the bridge flies its true plant
        vehicle = sil_vehicle(vehicle)
        plant_params, nominal, gains = vehicle.plant, vehicle.nominal, vehicle.gains
    plant_params = plant_params if true_plant is None else true_plant
    state0 = state0 if initial_state is None else tuple(initial_state)
    dt = 1.0 / rate_hz
    steps = int(round(T * rate_hz))
    if gcs_url is not None:
        from .sil_gcs import parse_gcs_url

        parse_gcs_url(gcs_url)
        if any(f.kind == "cut_gcs" for f in faults):
            raise ConfigError("--fault cut_gcs with --gcs: the ground station attached keeps the ground link alive")

    hub = bridge_bus = None
    if can_interface is None:
        from autopilot.links.can.hub import CanHub, start_hub_process

        if hub_mode == "bridge":  # the bridge hosts the hub and is on the bus without a socket
            hub = CanHub()
            bridge_bus = hub.local_bus(can_channel)
        elif hub_mode == "process":
            hub = start_hub_process()
        else:
            raise ConfigError(f"--can-hub {hub_mode!r}: expected bridge or process")
        bus = {"interface": "socketcand", "channel": can_channel, "host": "127.0.0.1", "port": hub.port}
    else:
        bus = {"interface": can_interface, "channel": can_channel}
    mav_port = free_udp_port()
    cfg = {
        "vehicle": nominal.to_dict() if vehicle is None else str(vehicle.path),
        # the simulation flies the paper's controller unless asked (--current-compensation, --set), as
        # in-process does: all of the in-process gains, since the daemon's own defaults are the
        # vehicle's (pre-filter, current gains: docs/controller-current.md) and change with it
        "controller": {"kind": controller, "estimate_factor": ef, "current_compensation": False,
                       "gains": dataclasses.asdict(gains)},
        "loop": {"rate_hz": rate_hz, "clock": "wall" if realtime else "lockstep",
                 # two processes in lock step: each may poll its CPU, where there are two
                 "lockstep_spin_s": spin_s},
        # the bridge logs the whole bus (nav out, commands and status in)
        "can": bus | {"log": None, "actuator_protocol": can_protocol},
        "mavlink": {"connect": f"udpin:127.0.0.1:{mav_port}"},
        "state_dir": str(out / "state"),
        "reference_scenario": reference_scenario,
    }
    for key, value in (overrides or {}).items():
        node = cfg
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    cfg_path = out / "daemon.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    from autopilot.daemon.config import load_config

    daemon_cfg = load_config(cfg_path)  # refuse a bad override here, with the key, before starting
    # The bridge (plant FMU, possibly compiled now, and its side of the bus) is ready before the
    # daemon starts: a hub the bridge hosts serves the daemon's connection only when it polls.
    bridge = daemon = relay = None
    daemon_log = open(out / "daemon.log", "w", encoding="utf-8")
    try:
        dronecan = None
        if can_protocol == "dronecan":  # the ESC/servo node on its own connection to the bus
            from .sil_dronecan import DroneCanActuators

            dronecan = DroneCanActuators(hub.local_bus(can_channel) if bridge_bus is not None else bus,
                                         daemon_cfg.can["dronecan"], dt)
        bridge = Bridge(bridge_bus or bus, plant_params, state0, dt, daemon_cfg.actuators, out / "can.log", realtime,
                        spin_s, current=current, nav_errors=nav_errors, thrusters=thrusters, dronecan=dronecan)
        prefix = os.environ.get("AUV_SIL_DAEMON_PREFIX", "").split()  # e.g. a profiler, for development
        daemon = subprocess.Popen(prefix + daemon_command() + ["--config", str(cfg_path), "--flight-log",
                                                      str(out / "flight_log.csv"), *daemon_args],
                                  stdout=daemon_log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        bridge.handshake(daemon, timeout_s=30.0)
        gcs = GroundStation(mav_port, out / "mavlink.tlog")
        if gcs_url is not None:
            from .sil_gcs import GcsRelay

            relay = GcsRelay(mav_port, gcs_url).start()
        if realtime:  # the daemon runs on its own clock: keep its nav fresh while we set up
            bridge.keepalive_start()
        if mission is not None:
            _run([*mission_command(), "upload", str(mission), "--connect", f"udpout:127.0.0.1:{mav_port}", "-q"])
        _run([*mission_command(), "start", "--arm", "--connect", f"udpout:127.0.0.1:{mav_port}", "-q"])
        bridge.keepalive_stop()
        wall0 = time.perf_counter()
        rows = bridge.fly(steps, faults, gcs, progress, stop_when_complete=mission is not None and stop_at_mission_end,
                          mission_timeout_s=mission_timeout_s)
        wall = time.perf_counter() - wall0
        if progress is not None:
            progress.done()
        gcs_summary = gcs.finish()
    finally:
        if relay is not None:
            relay.close()
        if bridge is not None:
            bridge.close()
        if daemon is not None and daemon.poll() is None:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(10)
            except subprocess.TimeoutExpired:
                daemon.kill()
        daemon_log.close()
        if hub is not None:
            hub.stop()
    result = _finish(out, rows, wall, sc, sc_name, controller, rate_hz, gcs_summary, mission, plot, daemon.returncode,
                     bridge, daemon_cfg.origin)
    result.timing = bridge.timing_ms()
    return result


#: The limit of a mission run without --duration whose mission does not end by itself [s].
OPEN_MISSION_LIMIT_S = 600.0


def mission_run_limit_s(mission_path, nominal) -> float:
    """How long a mission run flies without ``--duration`` [s]: the mission's planned time plus a
    margin (:mod:`mission.flight_plan`), or :data:`OPEN_MISSION_LIMIT_S` for one that never ends."""
    from autopilot.core import loiter
    from autopilot.core.guidance import GuidanceSettings
    from mission import formats
    from mission.flight_plan import planned_flight

    g = GuidanceSettings()
    flight = planned_flight(formats.load(mission_path), cruise_speed_mps=g.cruise_speed_mps,
                            loiter_radius_m=g.loiter_radius_m,
                            loiter_speed_mps=lambda r: loiter.max_loiter_speed_mps(nominal, r, g.r_max_radps))
    return flight.run_limit_s() if math.isfinite(flight.time_s) else OPEN_MISSION_LIMIT_S


def _run(cmd: list[str]) -> None:
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[-4:])}: {p.stderr.strip() or p.stdout.strip()}")


class Bridge:
    """Steps the plant FMU and exchanges nav / command frame groups with the daemon."""

    FIRST_FLIGHT_TICK = 1  # tick 0 is the handshake

    def __init__(self, bus, params, state0, dt, layout, log_path, realtime, spin_s=LOCKSTEP_SPIN_S, current=None,
                 nav_errors=None, thrusters=None, dronecan=None):
        """``bus``: a bus configuration mapping, or an open python-can bus (a hub's local bus);
        ``spin_s``: how long to poll for the daemon's answer before blocking [s]; ``current``: the
        ocean current (None: still water); ``nav_errors``: applied to every flight tick's nav;
        ``dronecan``: the actuators answer over DroneCAN (:class:`~autopilot.sim.sil_dronecan.DroneCanActuators`)."""
        self.dronecan = dronecan
        from .ocean import NO_CURRENT

        from autopilot.links.can.vehicle import CanNavPublisher
        from plant_fmu.plant import FmuPlant

        if isinstance(bus, dict):
            self.pub = CanNavPublisher(bus, log_path=log_path)
        else:
            self.pub = CanNavPublisher(bus=bus, log_path=log_path)
        if dronecan is not None and self.pub.logger is not None:
            dronecan.log_to(self.pub.logger)
        self.plant = FmuPlant(params, state0, max_step=0.0025, thrusters=thrusters)
        self.thrusters = thrusters
        self.dt = dt
        self.layout = layout or default_layout()
        self.realtime = realtime
        self.resends = 0
        self.spin_s = spin_s
        self.wait_policy = AdaptiveSpin(spin_s)  # spin only while it pays (contended CPUs: block)
        self._tick_s: list[float] = []  # lock step: wall time of each flight tick
        self._wait_s: list[float] = []  # of which: waiting for the daemon's answer
        self.current = current or NO_CURRENT
        self.nav_errors = nav_errors
        if nav_errors is not None:
            nav_errors.reset(dt)
        self.navs: dict[int, tuple] = {}  #: flight tick -> the nav solution sent (with nav errors)

    def handshake(self, daemon, timeout_s: float) -> None:
        if self.dronecan is not None:
            from .sil_dronecan import wait_for_first_answer

            return wait_for_first_answer(self.dronecan, lambda: self.pub.send_nav(0, 0.0, self.plant.state), daemon,
                                         timeout_s)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if daemon.poll() is not None:
                raise RuntimeError(f"the daemon exited with {daemon.returncode} (see daemon.log)")
            self.pub.send_nav(0, 0.0, self.plant.state)
            if self.pub.receive_commands(0, timeout_s=0.25) is not None:
                return
        raise RuntimeError("the daemon did not answer on the CAN bus")

    def keepalive_start(self) -> None:
        import threading

        self._keepalive = threading.Event()

        def run():
            while not self._keepalive.is_set():
                self.pub.send_nav(0, 0.0, self.plant.state)
                time.sleep(self.dt)

        self._keepalive_thread = threading.Thread(target=run, daemon=True)
        self._keepalive_thread.start()

    def keepalive_stop(self) -> None:
        if getattr(self, "_keepalive_thread", None) is not None:
            self._keepalive.set()
            self._keepalive_thread.join()
            self._keepalive_thread = None

    def exchange(self, tick: int, tov: float, state, corrupt: bool = False, nav_status=None, meanwhile=None):
        """Send nav ``tick`` and wait for the commands echoing it (resending if they are slow);
        ``meanwhile()`` runs once while the daemon computes (work kept off the tick's critical path)."""
        from autopilot.links.can.faults import corrupt_checksum

        kw = {} if nav_status is None else {"nav_status": nav_status}
        if corrupt:
            self.pub.send_frames(corrupt_checksum(self.pub.nav_frames(tick, tov, state, **kw)))
        for attempt in range(40):
            mark = self.dronecan.mark() if self.dronecan is not None else 0
            self.pub.send_nav(tick, tov, state, **kw)
            if meanwhile is not None and attempt == 0:
                meanwhile()
            wall0, cpu0 = time.monotonic(), time.thread_time()
            timeout_s = 0.01 if corrupt and attempt == 0 else 0.5
            if self.dronecan is not None:
                cmd = self.dronecan.wait_answer(mark, timeout_s)
            else:
                cmd = self.pub.receive_commands(tick, timeout_s=timeout_s, spin_s=self.wait_policy.spin_s())
            self.wait_policy.record(time.monotonic() - wall0, time.thread_time() - cpu0, cmd is not None)
            if cmd is not None:
                return cmd
            self.resends += 1
        raise RuntimeError(f"the daemon stopped answering at tick {tick}")

    def fly(self, steps, faults, gcs, progress, stop_when_complete, mission_timeout_s=None):
        from autopilot.links.can.protocol import NAV_ALL_VALID

        rows = []
        history = []  # (t, state) for delayed nav
        frozen = None
        dt = self.dt
        t_wall0 = time.monotonic()
        t_prev_send = 0.0
        for k in range(steps):
            t = k * dt
            state = self.plant.state
            if self.nav_errors is not None:  # the faults act on the navigation solution
                nav = self.nav_errors.measure(state)
                self.navs[self.FIRST_FLIGHT_TICK + k] = nav
            else:
                nav = state
            history.append((t, nav))
            tov, sent, status, corrupt = t, nav, NAV_ALL_VALID, False
            active = [f for f in faults if f.active(t, dt)]
            kinds = {f.kind for f in active}
            if "stale_nav" in kinds:
                frozen = frozen or (tov, sent)
                tov, sent = frozen
            else:
                frozen = None
            for f in active:
                if f.kind == "delay_nav":
                    lag = int(round(f.duration_s / dt))
                    tov, sent = history[max(0, len(history) - 1 - lag)]
            if "invalid_nav" in kinds:
                status = 0
            if "bad_pitch" in kinds:
                sent = sent[:3] + (1.45,) + sent[4:]
            corrupt = "corrupt_nav" in kinds
            gcs.set_alive("cut_gcs" not in kinds)
            if self.realtime:
                gcs.service()
                while time.monotonic() < t_wall0 + t:
                    time.sleep(0.0005)
                self.pub.send_nav(self.FIRST_FLIGHT_TICK + k, tov, sent, nav_status=status)
                self.pub.poll()
                cmd = self.pub.latest_commands() if self.dronecan is None else self.dronecan.latest()
            else:
                t_send = time.perf_counter()
                cmd = self.exchange(self.FIRST_FLIGHT_TICK + k, tov, sent, corrupt, status, meanwhile=gcs.service)
                t_cmd = time.perf_counter()
                if k:
                    self._tick_s.append(t_send - t_prev_send)
                    self._wait_s.append(t_cmd - t_send)
                t_prev_send = t_send
            thrusts = cmd.thrusts if cmd is not None else ()
            fins = cmd.fins if cmd is not None else ()
            tau = achieved_tau(self.layout, thrusts[: self.layout.n_thrusters], fins[: self.layout.n_fins],
                               u=state[5]) if cmd is not None else (0.0, 0.0, 0.0)
            rows.append((self.FIRST_FLIGHT_TICK + k, t, state, tau, cmd.enable if cmd else False,
                         cmd.failsafe if cmd else False, sorted(kinds)))
            if self.dronecan is not None:
                self.dronecan.after_tick(k)
            self.plant.set_inputs(tau, self.current.ned(t))
            self.plant.step(dt)
            if progress is not None and k % 100 == 0:
                progress(k, steps, f"t {t:.0f} s, {len(gcs.reached)} items reached, u {state[5]:.2f} m/s")
            if stop_when_complete and gcs.mission_complete and k % 100 == 0:
                break
            if mission_timeout_s is not None and t > mission_timeout_s:
                break
        return rows

    def timing_ms(self) -> dict:
        """Lock-step tick timing (see :attr:`SilResult.timing`); empty in real time."""
        if not self._tick_s:
            return {}
        from autopilot.stats import percentile

        tick, wait = percentile(self._tick_s, 50), percentile(self._wait_s, 50)
        w = self.wait_policy.summary()
        return {"tick_ms": tick * 1e3, "wait_ms": wait * 1e3, "bridge_ms": (tick - wait) * 1e3,
                "ticks": len(self._tick_s), "spun_fraction": w["spun"] / max(w["spun"] + w["blocked"], 1)}

    def close(self):
        if self.dronecan is not None:
            self.dronecan.close()
        self.pub.close()
        self.plant.close()


class GroundStation:
    """The SIL's MAVLink peer: heartbeats (cut by ``cut_gcs``), mission progress, a .tlog."""

    #: Wall-clock heartbeat period [s]: well inside the shortest ground-link timeout a test sets
    #: (0.5 s), so only a cut link trips the failsafe (ground stations send at 1 Hz).
    HEARTBEAT_PERIOD_S = 0.2

    def __init__(self, port: int, tlog: Path):
        from mission.mavlink2 import mavlink, mavutil

        self._heartbeat = (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190)
        # .tlog: 8-byte big-endian microsecond timestamp + the raw message, as MAVProxy writes it
        # (pymavlink's own setup_logfile is not applied on UDP links); read it with mavlogdump.py.
        self.tlog = open(tlog, "wb")
        self.alive = True
        self.reached: list[int] = []
        self.items_total: int | None = None
        self.mission_complete = False
        self._last_hb = 0.0
        self.service()

    def set_alive(self, alive: bool) -> None:
        self.alive = alive

    def service(self) -> None:
        now = time.monotonic()
        if self.alive and now - self._last_hb > self.HEARTBEAT_PERIOD_S:
            self.conn.mav.heartbeat_send(*self._heartbeat)
            self._last_hb = now
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                break
            kind = msg.get_type()
            if kind != "BAD_DATA":
                self.tlog.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())
            if kind == "MISSION_ITEM_REACHED" and msg.seq not in self.reached:
                self.reached.append(msg.seq)
            elif kind == "MISSION_CURRENT":
                total = getattr(msg, "total", 0)
                if total:
                    self.items_total = total
            elif kind == "STATUSTEXT" and "mission complete" in msg.text:
                self.mission_complete = True

    def finish(self) -> dict:
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            self.service()
            time.sleep(0.02)
        self.tlog.close()
        self.conn.close()
        return {"reached": list(self.reached), "total": self.items_total, "complete": self.mission_complete}


def _finish(out, rows, wall, scenario, name, controller, rate_hz, gcs, mission, plot, daemon_rc, bridge,
            origin=(0.0, 0.0)) -> SilResult:
    from .harness import SimResult, summarize, world_summary, write_timeseries_csv

    log_rows = _read_flight_log(out / "flight_log.csv")
    res = SimResult(scenario)
    flight = [r for r in rows if r[0] in log_rows and log_rows[r[0]]["ref"] is not None]
    for tick, t, state, tau, *_ in flight:
        res.t.append(t)
        res.states.append(state)
        res.refs.append(log_rows[tick]["ref"])
        res.taus.append(log_rows[tick]["tau"])
        res.applied.append(tau)  # what the bridge's plant was given: the actuator commands' output
        if tick in bridge.navs:
            res.navs.append(bridge.navs[tick])
        if log_rows[tick]["est"] is not None:
            res.ratios.append(list(log_rows[tick]["est"]))  # the daemon logs min and max only
    if not res.t:
        raise RuntimeError("the daemon flew nothing (see daemon.log)")
    summary = summarize(res, controller, "fmu", "daemon", rate_hz, wall)
    summary["scenario"] = name
    summary["wall_time_s"] = wall
    summary["realtime_factor"] = len(rows) / rate_hz / wall if wall > 0 else None
    summary["daemon_exit_code"] = daemon_rc
    summary.update(world_summary(bridge.current, True, bridge.nav_errors, res))
    summary["actuator_saturated_fraction"] = None  # the daemon allocates; its log does not say
    td = bridge.thrusters
    summary["thruster_dynamics"] = None if td is None else {"time_constant_s": td.time_constant_s,
                                                            "rate_limit": list(td.rate_limit)}
    summary["can_protocol"] = "dbc" if bridge.dronecan is None else "dronecan"
    #: transfers the dronecan ESC/servo node refused (any: a fault of the daemon's DroneCAN codec)
    summary["dronecan_peer_transfer_errors"] = None if bridge.dronecan is None else bridge.dronecan.transfer_errors
    failsafe_ticks = [r for r in rows if r[5]]
    summary["failsafe_first_t_s"] = failsafe_ticks[0][1] if failsafe_ticks else None
    summary["stopped_by"] = ("mission_complete" if mission is not None and gcs["complete"]
                             else "failsafe" if failsafe_ticks else "duration")
    if mission is not None:
        from mission import formats

        m = formats.load(mission)
        from mission import model as mm

        summary["mission_items_total"] = gcs["total"] or len(m.items)
        summary["mission_waypoints_total"] = len(mm.to_waypoints(m, mm.Origin(), 1.5, 4.0))
        summary["mission_items_reached"] = len(gcs["reached"])
        summary["mission_reached_seqs"] = gcs["reached"]
        summary["mission_complete"] = bool(gcs["complete"])
        from .survey_metrics import survey_summary  # cross-track error along a survey's legs
        summary.update(survey_summary(m, res.states))
        summary.update(_plan_deviation(m, flight, log_rows))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    write_timeseries_csv(res, out / "timeseries.csv")
    with open(out / "bridge.csv", "w", encoding="utf-8") as fh:
        fh.write(",".join(["tick", "t", *STATE_NAMES, "tau_u", "tau_q", "tau_r", "enable", "failsafe", "faults"]) + "\n")
        for tick, t, state, tau, en, fs, kinds in rows:
            fh.write(",".join([str(tick), repr(t), *map(repr, state), *map(repr, tau), str(int(en)), str(int(fs)),
                               "+".join(kinds)]) + "\n")
    if plot:
        from mission import survey_file
        from .plots import write_plots

        plan = _plan_for_plots(mission, res.states) if mission is not None else None
        write_plots(res.t, res.states, res.refs, res.taus, [], out, title=f"{name} (daemon)",  # no per-estimate log
                    applied=res.applied, plan=plan, fence=_fence_for_plots(mission, origin),
                    polygon=survey_file.load_polygon(mission) if mission is not None else ())
    return SilResult(summary, rows, ok=daemon_rc == 0 and not math.isnan(summary["final_position_error_m"]))


def _plan_for_plots(mission_path, states) -> list[tuple[float, float, float, float]]:
    """The planned path with acceptance radii (n, e, d, r) [m] from the first flown state."""
    from mission import formats
    from mission.deviation import planned_waypoints

    return planned_waypoints(formats.load(mission_path), states[0])


def _fence_for_plots(mission_path, origin):
    """(fence list, origin) of a .plan mission file as the daemon was given it (None: no fence)."""
    if mission_path is None:
        return None
    from mission import model as mm
    from mission.plan_fence import load_all

    fence = load_all(mission_path)[1]
    return (fence, mm.Origin(*origin)) if len(fence) else None


def _plan_deviation(mission, flight, log_rows) -> dict:
    """``plan_deviation_*_m`` over the ticks the daemon flew the mission (not the hold after it)."""
    from mission.deviation import planned_path, plan_deviation

    track = [state for tick, _, state, *_ in flight if log_rows[tick]["mode"] == "MISSION"]
    if not track:
        return plan_deviation([], [])
    return plan_deviation(planned_path(mission, track[0]), track)


def _read_flight_log(path: Path) -> dict[int, dict]:
    out = {}
    if not path.exists():
        return out
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
        i_ref = header.index("x_d")
        i_tau = header.index("tau_u")
        for line in fh:
            f = line.rstrip("\n").split(",")
            ref = None if f[i_ref] == "" else tuple(float(v) for v in f[i_ref:i_ref + 10])
            i_est = header.index("estimate_ratio_min")
            est = None if f[i_est] == "" else (float(f[i_est]), float(f[i_est + 1]))
            out[int(f[0])] = {"ref": ref, "tau": tuple(float(v) for v in f[i_tau:i_tau + 3]), "mode": f[2],
                              "failsafe": f[4], "est": est}
    return out
