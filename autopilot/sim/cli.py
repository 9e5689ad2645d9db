"""``auv-sim``: closed-loop simulation runs.

    auv-sim run --scenario NAME|FILE.yaml [--vehicle NAME|FILE.yaml] [--controller saturated|unsaturated] [--plant fmu|python]
                [--loop in-process|daemon] [--duration S] [--estimate-factor F] [--rate HZ]
                [--current SPEED[@DIRECTION_DEG]] [--actuator-limits on|off]
                [--nav-noise off|default|FILE.yaml] [--nav-seed N]
                [--thruster-time-constant S] [--thruster-rate-limit U,Q,R]
                [--current-compensation | --no-current-compensation] [--actuator-aware on|off]
                [--out DIR] [--no-plot]
                [--loop daemon [--mission FILE] [--realtime] [--gcs [URL]] [--fault KIND@T[:D]] ...]
    auv-sim scenarios
    auv-sim vehicles
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

from autopilot.core.controller import CONTROLLER_KINDS, ControllerInputError
from autopilot.core.params import ConfigError

from . import navigation_errors
from .harness import PLANTS, run_scenario, write_timeseries_csv
from .ocean import Current
from .scenarios import SCENARIOS

LOOPS = ("in-process", "daemon")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-sim", description="Closed-loop AUV simulation runs")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one scenario in closed loop")
    run.add_argument("--scenario", default=None, help="a named scenario (auv-sim scenarios) or a scenario YAML file")
    run.add_argument("--vehicle", default=None, metavar="NAME|FILE",
                     help="a vehicle file: a shipped one by name (auv-sim vehicles) or a path; its nominal model, "
                          "true plant and actuators, gains and guidance fly the scenario (default: the scenario's, "
                          "the paper's vehicle)")
    run.add_argument("--controller", choices=CONTROLLER_KINDS, default="saturated")
    run.add_argument("--plant", choices=PLANTS, default="fmu")
    run.add_argument("--loop", choices=LOOPS, default="in-process")
    run.add_argument("--duration", type=float, default=None, help="override the scenario duration [s]")
    run.add_argument("--estimate-factor", type=float, default=None, help="initial estimates / true values")
    run.add_argument("--rate", type=float, default=100.0, help="control rate [Hz]")
    run.add_argument("--out", default=None,
                     help="output folder (default: a new runs/NAME-YYYYMMDD-HHMMSS, named after the run)")
    run.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    run.add_argument("--no-mcap", action="store_true",
                     help="skip OUT/run.mcap (every log of the run in one MCAP file: auv-log export)")
    add_controller_options(run)
    add_world_options(run)
    add_daemon_options(run)
    sub.add_parser("scenarios", help="list the named scenarios")
    sub.add_parser("vehicles", help="list the shipped vehicle files")
    return p


def add_controller_options(run: argparse.ArgumentParser) -> None:
    """Controller options beyond the paper (docs/controller-current.md)."""
    run.add_argument("--current-compensation", action=argparse.BooleanOptionalAction, default=None,
                     help="adapt an ocean-current estimate in the controller (default off, the paper's law, "
                          "in-process and --loop daemon alike; the daemon on a vehicle ships it on)")
    run.add_argument("--actuator-aware", choices=("on", "off"), default=None,
                     help="part-2 saturation levels from the actuator capacity and adaptation frozen while the "
                          "allocation saturates (default: on with --actuator-limits on; --loop daemon: on)")


def daemon_controller_overrides(args) -> list[str]:
    """The controller options as daemon config overrides (``--set``) for ``--loop daemon``."""
    out = []
    if args.current_compensation is not None:
        out.append(f"controller.current_compensation={'true' if args.current_compensation else 'false'}")
    if args.actuator_aware is not None:
        out.append(f"controller.actuator_aware={'true' if args.actuator_aware == 'on' else 'false'}")
    return out


def add_world_options(run: argparse.ArgumentParser) -> None:
    """The ocean and the vehicle as they are (in-process and software in the loop alike)."""
    run.add_argument("--current", type=Current.parse, default=None, metavar="SPEED[@DIRECTION_DEG]",
                     help="ocean current [m/s] flowing toward DIRECTION_DEG (clockwise from north, default 0); "
                          "overrides the scenario's current")
    run.add_argument("--actuator-limits", choices=("on", "off"), default="on",
                     help="pass the demand through the daemon's allocation and actuator limits (default on)")
    run.add_argument("--nav-noise", default="off", metavar="off|default|FILE.yaml",
                     help="navigation errors (noise, bias, quantisation, delay per signal); default: a DVL/INS "
                          "solution, see autopilot/sim/nav_noise_default.yaml")
    run.add_argument("--nav-seed", type=int, default=1, help="seed of the navigation errors (default 1)")
    run.add_argument("--thruster-time-constant", type=float, default=0.0, metavar="S",
                     help="first-order lag of the thrusters' forces in the plant FMU [s] (default 0: none)")
    run.add_argument("--thruster-rate-limit", default="0,0,0", metavar="U,Q,R",
                     help="rate limits of surge force [N/s], pitch and yaw moments [N m/s] (0: none, the default)")


def thruster_dynamics(args):
    """The FMU's thruster parameters from the command line; None when they are all off."""
    from plant_fmu.plant import ThrusterDynamics

    try:
        rates = tuple(float(v) for v in args.thruster_rate_limit.split(","))
        if len(rates) != 3:
            raise ValueError(f"expected 3 rate limits U,Q,R, got {args.thruster_rate_limit!r}")
        td = ThrusterDynamics(args.thruster_time_constant, rates)
    except ValueError as exc:
        raise ConfigError(f"--thruster-time-constant / --thruster-rate-limit: {exc}") from None
    return None if td.is_off else td


def add_daemon_options(run: argparse.ArgumentParser) -> None:
    """Options of ``--loop daemon`` (software in the loop, :mod:`autopilot.sim.sil`); ignored in-process."""
    g = run.add_argument_group("software in the loop (--loop daemon)")
    g.add_argument("--mission", help="mission file (QGC WPL, .plan, YAML) uploaded to the daemon and flown")
    g.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lock step")
    g.add_argument("--can-interface", default=None, help="CAN bus for the run (default: the loopback hub)")
    g.add_argument("--can-channel", default="vcan0")
    g.add_argument("--can-protocol", choices=("dbc", "dronecan"), default="dbc",
                   help="the actuators on the DBC command frames (default) or on DroneCAN: the bridge plays "
                        "the ESC and servo nodes, built with the dronecan package")
    g.add_argument("--can-hub", choices=("bridge", "process"), default="bridge",
                   help="where the loopback hub runs: inside the bridge (default; the bridge is on the bus "
                        "without a socket) or as its own auv-can-hub process")
    g.add_argument("--gcs", nargs="?", const="udpout:127.0.0.1:14550", default=None, metavar="URL",
                   help="forward the vehicle's MAVLink to your ground station too (udpout:HOST:PORT or "
                        "udpin:HOST:PORT; default udpout:127.0.0.1:14550, where QGroundControl and MAVProxy "
                        "listen); best with --realtime")
    g.add_argument("--fault", action="append", default=[], help="inject a fault: KIND@T[:D] (repeatable)")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="daemon config override, e.g. failsafe.nav_lost=surface (repeatable)")


def run_daemon_loop(args) -> int:
    """``auv-sim run --loop daemon``: the run, its summary on the terminal; 0 if it flew as asked."""
    from .sil import Fault, run_sil   # here: fmpy and the FMU build load only for daemon runs

    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        overrides[key] = yaml.safe_load(value)
    if args.gcs is not None:
        from .sil_gcs import connect_hint

        print(f"ground station: the vehicle's MAVLink goes to {args.gcs}; attach with {connect_hint(args.gcs)}",
              flush=True)
    result = run_sil(
        scenario=args.scenario, mission=args.mission, out=Path(args.out), controller=args.controller,
        rate_hz=args.rate, duration=args.duration, estimate_factor=args.estimate_factor,
        realtime=args.realtime, can_interface=args.can_interface, can_channel=args.can_channel,
        faults=[Fault.parse(f) for f in args.fault], overrides=overrides, plot=not args.no_plot, hub_mode=args.can_hub,
        current=args.current, nav_errors=_nav_errors_from_args(args), thrusters=thruster_dynamics(args),
        gcs_url=args.gcs, progress=ProgressBar(f"SIL {args.mission or args.scenario or 'mission'}"),
        can_protocol=args.can_protocol, vehicle=args.vehicle,
    )
    print_summary(result.summary, Path(args.out), plots=not args.no_plot)
    write_mcap_log(args)
    if not result.ok:
        return 1
    s = result.summary
    if args.mission is not None and s.get("stopped_by") != "mission_complete":
        print(f"auv-sim: the run was stopped by its {s['stopped_by']} at {s['duration_s']:.0f} s before the mission "
              f"completed ({s.get('mission_items_reached')} of {s.get('mission_items_total')} items reached); "
              "a longer --duration flies it further", file=sys.stderr)
        return EXIT_MISSION_INCOMPLETE
    return 0


#: ``auv-sim run --mission`` exits with this when the run ended before the mission did.
EXIT_MISSION_INCOMPLETE = 3


def _nav_errors_from_args(args):
    from .navigation_errors import from_choice

    if args.actuator_limits == "off":
        raise ConfigError("--actuator-limits off: the daemon always allocates within the actuator limits")
    return from_choice(args.nav_noise, args.nav_seed)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "vehicles":
        from autopilot.vehicle_files import load_vehicle, vehicle_names

        for name in vehicle_names():
            print(f"{name:<10}  {load_vehicle(name).description}")
        return 0
    if args.command == "scenarios":
        width = max(len(n) for n in SCENARIOS)
        for name, sc in SCENARIOS.items():
            print(f"{name:<{width}}  {sc.duration_s:>5.0f} s  {sc.description}")
        return 0
    if args.out is None:
        args.out = str(new_run_dir(args))
        print(f"auv-sim: writing {args.out}", flush=True)
    try:
        if args.loop == "daemon":
            args.set = daemon_controller_overrides(args) + list(args.set)
            return run_daemon_loop(args)
        return run_in_process(args)
    except (ConfigError, ControllerInputError, FileNotFoundError) as exc:
        print(f"auv-sim: {exc}", file=sys.stderr)
        return 2


def new_run_dir(args, root: Path = Path("runs")) -> Path:
    """A new folder (created) no run has written yet, named after the run: ``runs/box-20261218-151200`` (a second
    one started within the same second gets ``-2``, ...)."""
    source = args.mission or args.scenario or "paper"
    name = Path(source).stem if source.endswith((".yaml", ".yml", ".plan", ".txt", ".waypoints")) else source
    base = root / f"{name}{'-daemon' if args.loop == 'daemon' else ''}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, n = base, 1
    while True:
        try:
            out.mkdir(parents=True)  # made here: a run started alongside cannot take it too
            return out
        except FileExistsError:
            n += 1
            out = base.with_name(f"{base.name}-{n}")


def run_in_process(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = args.scenario or "paper"
    bar = ProgressBar(f"{scenario} ({args.controller}, {args.plant})")
    res = run_scenario(
        scenario, controller=args.controller, plant=args.plant, rate_hz=args.rate,
        duration=args.duration, estimate_factor=args.estimate_factor, progress=bar,
        current=args.current, actuator_limits=args.actuator_limits == "on",
        nav_errors=navigation_errors.from_choice(args.nav_noise, args.nav_seed), thrusters=thruster_dynamics(args),
        current_compensation=bool(args.current_compensation),
        actuator_aware=None if args.actuator_aware is None and args.vehicle else
        (args.actuator_limits == "on") if args.actuator_aware is None else args.actuator_aware == "on",
        vehicle=args.vehicle,
    )
    bar.done()
    write_outputs(res.summary, res, out, plot=not args.no_plot)
    print_summary(res.summary, out, plots=not args.no_plot)
    write_mcap_log(args)
    return 0


def write_outputs(summary: dict, res, out: Path, plot: bool = True) -> None:
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    write_timeseries_csv(res, out / "timeseries.csv")
    if plot:
        from .plots import write_plots

        write_plots(res.t, res.states, res.refs, res.taus, res.ratios, out, title=run_title(summary),
                    applied=res.applied, plan=res.plan or None)


def run_title(summary: dict) -> str:
    """The plots' title: the scenario, and for a replayed campaign run the campaign and the run."""
    c = summary.get("campaign")
    return summary["scenario"] + (f" - campaign {c['dir']}, run {c['run_id']}" if c else "")


def write_mcap_log(args) -> None:
    """OUT/run.mcap from the run's logs, after the run (off the control path), unless --no-mcap."""
    if args.no_mcap:
        return
    from autopilot.logs.export import export_run

    t0 = time.monotonic()
    counts = export_run(args.out, Path(args.out) / "run.mcap",
                        progress=lambda text: print(f"run.mcap: {text} ({time.monotonic() - t0:.0f} s)", file=sys.stderr,
                                                    flush=True))
    print(f"wrote {args.out}/run.mcap ({sum(counts.values())} messages, {len(counts)} channels; "
          "PlotJuggler and Foxglove open it)")


def print_summary(s: dict, out: Path, plots: bool = True) -> None:
    def fmt(v):
        return "never" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))

    keys = ("settle_time_1m_s", "settle_time_0p1m_s", "final_position_error_m", "steady_error_m", "peak_tau_u_N",
            "peak_tau_q_Nm", "peak_tau_r_Nm", "estimate_ratio_min", "estimate_ratio_max", "realtime_factor")
    for k in keys:
        print(f"  {k:<24} {fmt(s.get(k))}")
    for k in ("mission_items_total", "mission_items_reached", "mission_complete"):
        if k in s:
            print(f"  {k:<24} {fmt(s[k])}")
    print(f"wrote {out}/summary.json, timeseries.csv" + (" and plots" if plots else ""))


class ProgressBar:
    """A one-line terminal progress bar (only drawn on a TTY)."""

    def __init__(self, label: str, stream=None):
        # sys.stderr now, not when this module was imported (a test's captured stream may be closed)
        self.label, self.stream = label, stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty()
        self._next_line = 0.0

    #: Off a terminal (a log, CI), a line every this share of the run.
    LINE_EVERY = 0.1

    def __call__(self, k: int, total: int, detail: str = "") -> None:
        if not total:
            return
        frac = k / total
        tail = f" {detail}" if detail else ""
        if self.enabled:
            n = int(30 * frac)
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%{tail}\033[K")
            self.stream.flush()
        elif frac >= self._next_line:
            self.stream.write(f"{self.label}: {100 * frac:3.0f}%{tail}\n")
            self.stream.flush()
            self._next_line = frac + self.LINE_EVERY

    def done(self) -> None:
        if self.enabled:
            self.stream.write(f"\r{self.label} [{'#' * 30}] 100.0%\n")


if __name__ == "__main__":
    sys.exit(main())
