"""``auv-autopilot --config FILE`` (also ``python -m autopilot``): the autopilot daemon.

Starts with no vehicle on the bus (missing nav data keeps it disarmed and is reported), serves
MAVLink from the first second, and on SIGTERM / SIGINT sends zero commands and exits 0.
Exit codes: 0 clean shutdown, 2 invalid configuration or arguments, 3 a link could not be opened.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path

from autopilot.core.params import ConfigError

from .compiled_law import precompile_report, use_state_dir_cache, warm_up
from .paths import default_state_dir

log = logging.getLogger("autopilot")

SWITCH_INTERVAL_S = 2e-4

# The config key each command-line flag sets: an error in the value names the flag the user typed.
FLAG_KEYS = {"mavlink": "mavlink.connect", "can_interface": "can.interface", "can_channel": "can.channel",
             "can_host": "can.host", "can_port": "can.port", "state_dir": "state_dir", "clock": "loop.clock",
             "can_log": "can.log", "can_protocol": "can.actuator_protocol"}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-autopilot", description="AUV autopilot daemon")
    p.add_argument("--config", help="YAML configuration (default: the shipped default_config.yaml)")
    p.add_argument("--mavlink", help="pymavlink connection string, e.g. udpin:127.0.0.1:14550")
    p.add_argument("--can-interface", help="python-can interface (socketcan, socketcand, ...)")
    p.add_argument("--can-channel", help="CAN channel (can0, vcan0, ...)")
    p.add_argument("--can-host", help="socketcand host (interface socketcand)")
    p.add_argument("--can-port", type=int, help="socketcand port (interface socketcand)")
    p.add_argument("--state-dir", help="where the mission and parameters persist")
    p.add_argument("--clock", choices=("wall", "lockstep"), help="override loop.clock")
    p.add_argument("--can-log", help="write a bus log (.log / .asc / .blf)")
    p.add_argument("--can-protocol", choices=("dbc", "dronecan"),
                   help="override can.actuator_protocol: the actuators on DBC frames or on DroneCAN")
    p.add_argument("--flight-log", help="write a per-tick CSV of mode, reference and demanded forces")
    p.add_argument("--stats-out", help="write the loop statistics (JSON) here at shutdown")
    p.add_argument("--print-config", action="store_true", help="print the shipped default config and exit")
    p.add_argument("--precompile", action="store_true",
                   help="compile the control law into numba's cache (or load it), say what it cost, and exit")
    p.add_argument("--log-level", default="INFO", type=str.upper, choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    # before anything imports numba: a read-only install caches the compiled law in the state dir
    use_state_dir_cache(args.state_dir or default_state_dir())
    from .config import load_config

    if args.precompile:
        print(precompile_report())
        return 0
    if args.print_config:
        from .config import default_config_text

        print(default_config_text(), end="")
        return 0
    overrides = {key: getattr(args, flag) for flag, key in FLAG_KEYS.items()}
    try:
        config = load_config(args.config, overrides)
        daemon = open_daemon(config, flight_log=args.flight_log)
    except ConfigError as exc:
        print(f"auv-autopilot: invalid configuration: {name_the_flag(str(exc), args)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"auv-autopilot: cannot open a link: {exc}", file=sys.stderr)
        return 3

    # compile (or load) the law now: the loop must never stall on a first call
    log.info("control law compiled and loaded in %.2f s", warm_up())

    def on_signal(signum, _frame):
        log.info("signal %d: stopping", signum)
        daemon.stop_event.set()

    # The control loop shares the interpreter with the MAVLink threads: hand the GIL over quickly so
    # a tick never waits the default 5 ms for a background thread to yield.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    log.info("running: %s, clock %s, %.0f Hz, CAN %s:%s, MAVLink %s, state %s", config.source,
             config.loop.clock, config.loop.rate_hz, config.can["interface"], config.can["channel"],
             config.mavlink["connect"], config.state_dir)
    try:
        daemon.run()
    finally:
        daemon.shutdown()
        close_daemon(daemon)
        if args.stats_out:
            import json

            Path(args.stats_out).write_text(json.dumps({**daemon.stats.summary_ms(), **daemon.mcap_summary()}),
                                            encoding="utf-8")
    return 0


def name_the_flag(message: str, args) -> str:
    """``mavlink.connect: ...`` becomes ``--mavlink (mavlink.connect): ...`` when a flag set the key."""
    for flag, key in FLAG_KEYS.items():
        if getattr(args, flag) is not None and message.startswith(key + ":"):
            return f"--{flag.replace('_', '-')} ({key}){message[len(key):]}"
    return message


def prepare_state_dir(state_dir: Path) -> None:
    """Create the state directory and prove it takes a file, before any link opens."""
    import tempfile

    try:
        state_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=state_dir):
            pass
    except OSError as exc:
        raise ConfigError(f"state_dir: {state_dir}: cannot write there ({exc.strerror or exc})") from None


def read_signing_key(path: str) -> bytes:
    from autopilot.links.mavlink.server import load_signing_key

    try:
        return load_signing_key(path)
    except OSError as exc:
        raise ConfigError(f"mavlink.signing_key: {path}: cannot read the key file ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise ConfigError(f"mavlink.signing_key: {exc}") from None


def open_daemon(config, flight_log=None):
    """Build the links and the daemon from a validated configuration."""
    from mission.model import Origin

    from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
    from autopilot.parameters import ParameterStore

    from .ground import DaemonVehicle
    from .params_table import parameter_table
    from .runtime import Daemon

    state_dir = Path(config.state_dir)
    prepare_state_dir(state_dir)
    key = config.mavlink.get("signing_key")
    signing_key = read_signing_key(key) if key else None
    params = ParameterStore(state_dir, parameter_table(config))
    link = open_vehicle_link(config, bus_log_path(config.can.get("log"), state_dir))
    vehicle = DaemonVehicle(has_builtin_reference=config.reference_scenario is not None)
    server_config = ServerConfig(
        connect=config.mavlink["connect"], state_dir=state_dir, system_id=config.mavlink["system_id"],
        origin=Origin(config.origin[0], config.origin[1]), max_items=config.limits.max_mission_items,
        signing_key=signing_key,
        allow_non_loopback=True,  # the operator's config says where to serve; tests use 127.0.0.1
    )
    mcap_log = open_flight_mcap(config, state_dir, link)
    server = MavlinkServer(vehicle, server_config, params)
    report_state_warnings(server)
    try:
        server.start()
    except Exception:
        link.close()
        if mcap_log is not None:
            mcap_log.close()
        raise
    return Daemon(config, link, server, vehicle, params, flight_log, mcap_log)


def open_vehicle_link(config, log_path):
    """The vehicle link ``can.actuator_protocol`` names: the DBC commands, or DroneCAN actuators."""
    from autopilot import __version__
    from autopilot.links.can.bus import validate_bus_config
    from autopilot.links.can.link import CanVehicleLink

    from .config import bus_config

    bus = validate_bus_config(bus_config(config.can), "can")
    if config.can.get("actuator_protocol", "dbc") == "dbc":
        return CanVehicleLink(bus, log_path=log_path)
    from autopilot.links.can.dronecan.link import DroneCanVehicleLink

    major, minor = (int(part) for part in __version__.split(".")[:2])
    return DroneCanVehicleLink(bus, profile=config.can["dronecan"], rate_hz=config.loop.rate_hz,
                               telemetry_rate_hz=config.loop.telemetry_rate_hz, log_path=log_path,
                               software_version=(major, minor))


def open_flight_mcap(config, state_dir: Path, link):
    """The live MCAP log ``logging.mcap`` names; a path that cannot be written is a configuration error."""
    from autopilot.logs.mcap_live import mcap_log_path

    from .runtime import open_mcap_log

    try:
        return open_mcap_log(mcap_log_path(config.mcap_log, state_dir), config)
    except OSError as exc:
        link.close()
        raise ConfigError(f"logging.mcap: cannot write the log ({exc.strerror or exc}: {exc.filename})") from None


def report_state_warnings(server) -> None:
    """Log what loading the state directory found; a damaged file (moved aside) as an error."""
    damaged = [str(p) for p in server.state_problems]
    for warning in server.warnings:
        if any(warning.startswith(d) for d in damaged):
            log.error("state file damaged, the vehicle starts without it: %s", warning)
        else:
            log.warning("%s", warning)


def bus_log_path(setting, state_dir: Path) -> Path | None:
    """The bus log of this run: ``auto`` is ``<state_dir>/logs/can-<UTC>.log``."""
    from autopilot.logs.mcap_live import run_log_path

    return run_log_path(setting, state_dir, "can", "log")


def close_daemon(daemon) -> None:
    if daemon.server is not None:
        daemon.server.stop()
    daemon.link.close()


if __name__ == "__main__":
    sys.exit(main())
