"""``auv-autopilot --config FILE`` (also ``python -m autopilot``): the autopilot daemon.

Starts with no vehicle on the bus (missing nav data keeps it disarmed and is reported), serves
MAVLink from the first second, and on SIGTERM / SIGINT sends zero commands and exits 0.
Exit codes: 0 clean shutdown; 2 a start error: invalid configuration or arguments, or a link that
cannot be opened (unknown CAN interface, unresolvable host, refused connection), the message naming
the flag or the config key; 3 any other operating-system error at start.
"""

from __future__ import annotations

import argparse
import gc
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
    p.add_argument("--new-signing-key", metavar="PATH",
                   help="write a new MAVLink 2 signing key (a passphrase) to PATH, print how to use it, and exit")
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
    if args.new_signing_key:
        return write_signing_key(Path(args.new_signing_key))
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
    log.info("control law compiled and loaded in %.2f s", warm_up((config.controller_kind,)))
    log.info("start-up heap frozen: %d objects out of the collector's generations", freeze_start_up_heap())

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


def freeze_start_up_heap() -> int:
    """Collect once, then move every object alive (modules, the compiled law, config, links: about
    135,000, kept for the whole flight) out of the collector's generations (``gc.freeze``). A full
    collection of that heap took 118-185 ms (Intel Xeon, 2 shared cores): one in flight would miss a
    dozen ticks. After the freeze one scans only what the flight itself has allocated (0.01 ms).
    Returns how many objects are frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def write_signing_key(path: Path) -> int:
    """``--new-signing-key PATH``: a random passphrase (the key is its SHA-256, as MAVProxy and
    QGroundControl derive it) in a new file readable by its owner only; an existing file is kept."""
    import os
    import secrets

    passphrase = secrets.token_urlsafe(24)  # 32 characters, 192 bits
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        print(f"auv-autopilot: --new-signing-key: {path}: {exc.strerror or exc}"
              + (" (kept; remove it first to replace the key)" if isinstance(exc, FileExistsError) else ""),
              file=sys.stderr)
        return 2
    with os.fdopen(fd, "w", encoding="ascii") as fh:
        fh.write(passphrase + "\n")
    print(SIGNING_KEY_STEPS.format(path=path.resolve(), passphrase=passphrase))
    return 0


SIGNING_KEY_STEPS = """wrote a new MAVLink 2 signing key to {path} (keep it secret: anyone with it commands the vehicle)

daemon config (YAML):
  mavlink:
    signing_key: {path}

MAVProxy (its console, once connected):
  signing setup {passphrase}
  (or, to sign without sending the key to the vehicle again: signing key {passphrase})

QGroundControl: Application Settings > MAVLink > MAVLink 2 Signing: enter the key
  {passphrase}
  then send it to the vehicle or, when the vehicle already has it, just connect.

auv-mission: --signing-key {path}"""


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
        signing_key=signing_key, gcs_sysids=config.mavlink["gcs_sysids"],
        allow_non_loopback=True,  # the operator's config says where to serve; tests use 127.0.0.1
    )
    mcap_log = open_flight_mcap(config, state_dir, link)
    if signing_key is None:
        log.warning("MAVLink signing is off: any station on the link that sends a GCS heartbeat can command "
                    "the vehicle (auv-autopilot --new-signing-key PATH makes a key)")
    server = MavlinkServer(vehicle, server_config, params)
    report_state_warnings(server)
    try:
        server.start()
    except Exception as exc:
        link.close()
        if mcap_log is not None:
            mcap_log.close()
        if isinstance(exc, OSError):  # unresolvable host, refused connection, address in use, ...
            raise ConfigError(f"mavlink.connect: cannot open {config.mavlink['connect']!r} "
                              f"({exc.strerror or exc})") from None
        raise
    return Daemon(config, link, server, vehicle, params, flight_log, mcap_log)


def open_vehicle_link(config, log_path):
    """The vehicle link ``can.actuator_protocol`` names: the DBC commands, or DroneCAN actuators.
    A bus that cannot be opened is a configuration error naming the key (:func:`can_open_error`)."""
    import can

    from autopilot import __version__
    from autopilot.links.can.bus import validate_bus_config
    from autopilot.links.can.link import CanVehicleLink

    from .config import bus_config

    bus = validate_bus_config(bus_config(config.can), "can")
    try:
        if config.can.get("actuator_protocol", "dbc") == "dbc":
            return CanVehicleLink(bus, log_path=log_path)
        from autopilot.links.can.dronecan.link import DroneCanVehicleLink

        major, minor = (int(part) for part in __version__.split(".")[:2])
        return DroneCanVehicleLink(bus, profile=config.can["dronecan"], rate_hz=config.loop.rate_hz,
                                   telemetry_rate_hz=config.loop.telemetry_rate_hz, log_path=log_path,
                                   software_version=(major, minor))
    except (can.CanError, OSError) as exc:
        raise can_open_error(exc, bus) from None


def can_open_error(exc: Exception, bus: dict) -> ConfigError:
    """The bus could not be opened: the error, naming the key (and so the flag) most likely at fault:
    an unknown interface, a host that does not resolve, a port where nothing listens, a channel."""
    import socket

    import can

    cause = exc.__cause__ if exc.__cause__ is not None else exc
    if isinstance(exc, can.CanInterfaceNotImplementedError):
        key = "can.interface"
    elif isinstance(cause, socket.gaierror):
        key = "can.host"
    elif isinstance(cause, ConnectionRefusedError):
        key = "can.port"
    elif bus.get("interface") == "socketcand" and isinstance(cause, OSError):
        key = "can.host"
    else:
        key = "can.channel"
    where = (f"{bus.get('host')}:{bus.get('port')}" if bus.get("interface") == "socketcand"
             else f"{bus['interface']} {bus['channel']}")
    hint = ("; without a bus here: start one with `auv-can-hub --host 127.0.0.1 --port 29536` and run with "
            "`--can-interface socketcand --can-host 127.0.0.1 --can-port 29536`, or `--can-interface virtual` "
            "(a bus inside this process only)") if key == "can.channel" else ""
    return ConfigError(f"{key}: cannot open the CAN bus ({where}): {exc}{hint}")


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
