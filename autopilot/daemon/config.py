"""Daemon configuration: one YAML file, validated against a schema at start.

The shipped ``default_config.yaml`` (commented) is the base; a user file overrides it key by key
(mappings merge, everything else replaces). Any unknown key or bad value raises
:class:`~autopilot.core.params.ConfigError` naming the key (``failsafe.nav_lost: expected one of
...``). The result is a typed, frozen :class:`DaemonConfig`.
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from autopilot.core.allocation import ActuatorLayout, default_layout
from autopilot.core.controller import CONTROLLER_KINDS, ControllerGains
from autopilot.core.guidance import GuidanceSettings
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.daemon.paths import default_state_dir

FAILSAFE_ACTIONS = ("zero", "surface", "hold", "return")
#: nav_lost: ``ascend`` is the blind ascent (autopilot/daemon/navloss.py); the others, with no nav
#: state to steer with, put the actuators at zero.
NAV_LOST_ACTIONS = ("ascend", *FAILSAFE_ACTIONS)
CLOCKS = ("wall", "lockstep")
# pymavlink network transports: which ones connect out (need a host to reach)
NETWORK_TRANSPORTS = {"udpin": False, "udp": False, "tcpin": False, "udpout": True, "udpbcast": True, "tcp": True}

log = logging.getLogger("autopilot")


def default_config_text() -> str:
    return resources.files("autopilot.daemon").joinpath("default_config.yaml").read_text(encoding="utf-8")


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 100.0
    clock: str = "wall"
    realtime_priority: int | None = None
    cpu_affinity: tuple[int, ...] | None = None
    overrun_limit: int = 10
    telemetry_rate_hz: float = 10.0
    lockstep_spin_s: float = 0.0


@dataclass(frozen=True)
class FailsafeConfig:
    nav_timeout_s: float = 0.5
    nav_lost: str = "ascend"
    ascent_pitch_rad: float = 0.35
    nav_reject_rate_hz: float = 25.0
    gcs_timeout_s: float = 5.0
    gcs_lost: str = "continue"
    setpoint_timeout_s: float = 1.0
    setpoint_lost: str = "hold"
    limit_exceeded: str = "surface"
    controller_error: str = "zero"
    overrun: str = "hold"
    #: an ESC silent beyond ``can.dronecan.esc_timeout_s`` or reporting errors (DroneCAN actuators)
    actuator_fault: str = "surface"
    #: a geofence breach: back towards the origin (inside the fence), climbing to the surface on the
    #: way; ``surface``/``hold`` would keep a vehicle a current pushed out where it is, outside
    fence_action: str = "return"


@dataclass(frozen=True)
class LimitsConfig:
    max_depth_m: float = 100.0
    max_pitch_rad: float = 0.8
    max_mission_items: int = 1000


@dataclass(frozen=True)
class DaemonConfig:
    vehicle: VehicleParams
    controller_kind: str
    estimate_factor: float
    gains: ControllerGains
    guidance: GuidanceSettings
    acceptance_radius_m: float
    actuators: ActuatorLayout
    loop: LoopConfig
    can: dict[str, Any]
    mavlink: dict[str, Any]
    origin: tuple[float, float]
    limits: LimitsConfig
    failsafe: FailsafeConfig
    state_dir: Path
    reference_scenario: str | None = None
    current_compensation: bool = False  #: adapt an ocean-current estimate (docs/controller-current.md)
    actuator_aware: bool = True  #: part-2 levels from the actuator capacity, adaptation frozen while saturated
    mcap_log: str | None = None  #: ``logging.mcap``: ``auto``, a path, or None (no live MCAP log)
    #: the vehicle file the config named (``vehicle: NAME|FILE``), None: the ``vehicle`` mapping
    vehicle_file: str | None = None
    source: str = "default"
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)


def _flag(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    return value


# --- loading -----------------------------------------------------------------------------------------
def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> DaemonConfig:
    """Load ``path`` over the shipped defaults, apply ``overrides`` (dotted keys), validate."""
    data = yaml.safe_load(default_config_text())
    source = "default"
    if path is not None:
        try:
            with open(path, encoding="utf-8") as fh:
                user = yaml.safe_load(fh)
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                              "save the file as UTF-8") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: not valid YAML ({exc})") from None
        if user is None:
            log.warning("%s is empty: starting on the shipped defaults (auv-autopilot --print-config shows them)",
                        path)
            user = {}
        if not isinstance(user, Mapping):
            raise ConfigError(f"{path}: expected a mapping at the top level")
        try:
            data, user = _with_vehicle(data, user, Path(path).parent, overrides)
            data = _merge(data, user, "")
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
        source = str(path)
    elif isinstance((overrides or {}).get("vehicle"), str):
        data, _ = _with_vehicle(data, {}, Path("."), overrides)
    for dotted, value in (overrides or {}).items():
        if value is None or (dotted == "vehicle" and isinstance(value, str)):
            continue
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    try:
        return parse_config(data, source)
    except ConfigError as exc:  # name the file, unless an override (a command-line flag) set the key
        flagged = any(str(exc).startswith(f"{k}:") for k, v in (overrides or {}).items() if v is not None)
        raise ConfigError(f"{path}: {exc}" if path is not None and not flagged else str(exc)) from None


def _with_vehicle(data: dict, user: Mapping, base_dir: Path, overrides: Mapping | None) -> tuple[dict, dict]:
    """``vehicle: NAME|FILE`` (the user file's, or an override's): the vehicle file's sections
    (nominal model, actuators, gains, guidance, limits) over the shipped defaults, under the user's
    own keys. A mapping under ``vehicle`` is the nominal model itself, as before."""
    ref = (overrides or {}).get("vehicle")
    if not isinstance(ref, str):
        ref = user.get("vehicle")
        if not isinstance(ref, str):
            return data, dict(user)
        if ref not in _vehicle_names() and not Path(ref).is_absolute():
            ref = str(base_dir / ref)
    from autopilot.vehicle_files import load_vehicle

    try:
        vehicle = load_vehicle(ref)
    except ConfigError as exc:
        raise ConfigError(str(exc) if str(exc).startswith("vehicle:") else f"vehicle: {exc}") from None
    data = _merge(data, vehicle.daemon_sections(), "")
    data["vehicle_file"] = str(vehicle.path)
    return data, {k: v for k, v in user.items() if k != "vehicle"}


def _vehicle_names() -> list[str]:
    from autopilot.vehicle_files import vehicle_names

    return vehicle_names()


def _merge(base: dict, user: Mapping, where: str) -> dict:
    out = copy.deepcopy(base)
    for key, value in user.items():
        name = f"{where}{key}"
        if key not in base and key != "actuators" and where == "":
            raise ConfigError(f"{name}: unknown key (expected one of {', '.join(sorted(base))})")
        if isinstance(value, Mapping) and isinstance(base.get(key), Mapping):
            out[key] = _merge(base[key], value, f"{name}.")
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_config(data: Mapping[str, Any], source: str = "config") -> DaemonConfig:
    known = {"vehicle", "controller", "guidance", "actuators", "loop", "can", "mavlink", "origin", "limits",
             "failsafe", "state_dir", "reference_scenario", "logging", "vehicle_file"}
    _no_unknown(data, known, "")
    ctl = _section(data, "controller", {"kind", "estimate_factor", "gains", "current_compensation", "actuator_aware"})
    kind = ctl.get("kind", "saturated")
    if kind not in CONTROLLER_KINDS:
        raise ConfigError(f"controller.kind: expected one of {', '.join(CONTROLLER_KINDS)}, got {kind!r}")
    gui = dict(_section(data, "guidance", {*GuidanceSettings.__dataclass_fields__, "acceptance_radius_m"}))
    acceptance = _number(gui.pop("acceptance_radius_m", 4.0), "guidance.acceptance_radius_m", lo=0.0, strict=True)
    try:
        guidance = GuidanceSettings(**gui)
    except TypeError as exc:
        raise ConfigError(f"guidance: {exc}") from None
    layout = (ActuatorLayout.from_dict(data["actuators"], "actuators")
              if data.get("actuators") is not None else default_layout())
    return DaemonConfig(
        vehicle=VehicleParams.from_dict(data.get("vehicle", {}), "vehicle"),
        controller_kind=kind,
        estimate_factor=_number(ctl.get("estimate_factor", 0.4), "controller.estimate_factor", lo=0.0, strict=True),
        gains=ControllerGains.from_dict(ctl.get("gains", {}), "controller.gains"),
        guidance=guidance,
        acceptance_radius_m=acceptance,
        actuators=layout,
        loop=_loop(_section(data, "loop", {f for f in LoopConfig.__dataclass_fields__})),
        can=_can(_section(data, "can", None), layout),
        mavlink=_mavlink(_section(data, "mavlink", {"connect", "system_id", "signing_key", "gcs_sysids"})),
        origin=_origin(_section(data, "origin", {"lat_deg", "lon_deg"})),
        limits=_limits(_section(data, "limits", {f for f in LimitsConfig.__dataclass_fields__})),
        failsafe=_failsafe(_section(data, "failsafe", {f for f in FailsafeConfig.__dataclass_fields__})),
        state_dir=_state_dir(data.get("state_dir")),
        reference_scenario=_scenario_name(data.get("reference_scenario")),
        current_compensation=_flag(ctl.get("current_compensation", False), "controller.current_compensation"),
        actuator_aware=_flag(ctl.get("actuator_aware", True), "controller.actuator_aware"),
        mcap_log=_path_or_null(_section(data, "logging", {"mcap"}).get("mcap"), "logging.mcap"),
        vehicle_file=data.get("vehicle_file"),
        source=source,
        raw=dict(data),
    )


# --- sections ----------------------------------------------------------------------------------------
def _section(data: Mapping, key: str, allowed: set[str] | None) -> Mapping:
    value = data.get(key) or {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{key}: expected a mapping, got {type(value).__name__}")
    if allowed is not None:
        _no_unknown(value, allowed, f"{key}.")
    return value


def _no_unknown(value: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ConfigError(f"{where}{unknown[0]}: unknown key (expected one of {', '.join(sorted(allowed))})")


def _number(value: Any, key: str, lo: float | None = None, hi: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    if lo is not None and (value <= lo if strict else value < lo):
        raise ConfigError(f"{key}: must be {'>' if strict else '>='} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ConfigError(f"{key}: must be <= {hi}, got {value!r}")
    return float(value)


def _integer(value: Any, key: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{key}: expected an integer in [{lo}, {hi}], got {value!r}")
    return value


def _choice(value: Any, key: str, choices) -> str:
    if value not in choices:
        raise ConfigError(f"{key}: expected one of {', '.join(choices)}, got {value!r}")
    return value


def _loop(s: Mapping) -> LoopConfig:
    prio = s.get("realtime_priority")
    aff = s.get("cpu_affinity")
    if aff is not None:
        if not isinstance(aff, list) or not aff:
            raise ConfigError(f"loop.cpu_affinity: expected a non-empty list of CPU indices or null, got {aff!r}")
        aff = tuple(_integer(c, "loop.cpu_affinity", 0, 4095) for c in aff)
    return LoopConfig(
        rate_hz=_number(s.get("rate_hz", 100.0), "loop.rate_hz", 10.0, 1000.0),
        clock=_choice(s.get("clock", "wall"), "loop.clock", CLOCKS),
        realtime_priority=None if prio is None else _integer(prio, "loop.realtime_priority", 1, 99),
        cpu_affinity=aff,
        overrun_limit=_integer(s.get("overrun_limit", 10), "loop.overrun_limit", 1, 100000),
        telemetry_rate_hz=_number(s.get("telemetry_rate_hz", 10.0), "loop.telemetry_rate_hz", 0.0, 1000.0, strict=True),
        lockstep_spin_s=_number(s.get("lockstep_spin_s", 0.0), "loop.lockstep_spin_s", 0.0, 0.1),
    )


#: ``can.`` keys that are not the bus's (the bus keys: autopilot.links.can.bus)
CAN_LINK_KEYS = ("log", "actuator_protocol", "dronecan")
ACTUATOR_PROTOCOLS = ("dbc", "dronecan")


def bus_config(can: Mapping[str, Any]) -> dict[str, Any]:
    """The bus keys of a ``can`` section (what :func:`autopilot.links.can.bus.open_bus` takes)."""
    return {k: v for k, v in can.items() if k not in CAN_LINK_KEYS}


def _can(s: Mapping, layout) -> dict[str, Any]:
    from autopilot.links.can.bus import validate_bus_config
    from autopilot.links.can.dronecan.profile import parse_profile

    log = s.get("log")
    if log is not None and not isinstance(log, str):
        raise ConfigError(f"can.log: expected a path or null, got {log!r}")
    out = validate_bus_config(bus_config(s), "can")
    out["log"] = log
    out["actuator_protocol"] = _choice(s.get("actuator_protocol", "dbc"), "can.actuator_protocol", ACTUATOR_PROTOCOLS)
    out["dronecan"] = parse_profile(s.get("dronecan"), layout)  # checked with either protocol: no surprise later
    return out


def _path_or_null(value: Any, key: str) -> str | None:
    if value is not None and (not isinstance(value, str) or not value):
        raise ConfigError(f"{key}: expected auto, a path or null, got {value!r}")
    return value


def _mavlink(s: Mapping) -> dict[str, Any]:
    out = dict(s)
    if not isinstance(out.get("connect"), str) or ":" not in out["connect"]:
        raise ConfigError(f"mavlink.connect: expected a pymavlink connection string, got {out.get('connect')!r}")
    check_connection_string(out["connect"], "mavlink.connect")
    out["system_id"] = _integer(out.get("system_id", 1), "mavlink.system_id", 1, 255)
    key = out.get("signing_key")
    if key is not None and not isinstance(key, str):
        raise ConfigError(f"mavlink.signing_key: expected a path or null, got {key!r}")
    ids = out.get("gcs_sysids")
    if ids is not None and not isinstance(ids, list):
        raise ConfigError(f"mavlink.gcs_sysids: expected a list of system IDs 1-255 or null, got {ids!r}")
    out["gcs_sysids"] = tuple(_integer(v, "mavlink.gcs_sysids", 1, 255) for v in ids or ())
    return out


def check_connection_string(url: str, key: str) -> None:
    """Refuse a network endpoint pymavlink would fail on later (with a traceback): TRANSPORT:HOST:PORT,
    HOST not empty, PORT an integer in 0-65535 (1-65535 where we connect out)."""
    transport, _, rest = url.partition(":")
    if transport not in NETWORK_TRANSPORTS:
        return  # a serial device or a file: pymavlink's own syntax, checked when it opens
    host, sep, port = rest.rpartition(":")
    form = f"expected {transport}:HOST:PORT, got {url!r}"
    if not sep or not host:
        raise ConfigError(f"{key}: {form} (no host)" if sep else f"{key}: {form} (no port)")
    if port.startswith("-") and port[1:].isdigit():
        raise ConfigError(f"{key}: {form} (port {port} is negative: 0-65535)")
    if not port.isdigit():
        raise ConfigError(f"{key}: {form} (port {port!r} is not a number)")
    lo = 1 if NETWORK_TRANSPORTS[transport] else 0
    if not lo <= int(port) <= 65535:
        raise ConfigError(f"{key}: {form} (port {port} outside {lo}-65535)")


def _origin(s: Mapping) -> tuple[float, float]:
    return (_number(s.get("lat_deg", 0.0), "origin.lat_deg", -90.0, 90.0),
            _number(s.get("lon_deg", 0.0), "origin.lon_deg", -180.0, 180.0))


def _limits(s: Mapping) -> LimitsConfig:
    return LimitsConfig(
        max_depth_m=_number(s.get("max_depth_m", 100.0), "limits.max_depth_m", 0.0, 11000.0, strict=True),
        max_pitch_rad=_number(s.get("max_pitch_rad", 0.8), "limits.max_pitch_rad", 0.05, 1.35),
        max_mission_items=_integer(s.get("max_mission_items", 1000), "limits.max_mission_items", 1, 65535),
    )


def _failsafe(s: Mapping) -> FailsafeConfig:
    kw: dict[str, Any] = {}
    for key in ("nav_timeout_s", "gcs_timeout_s", "setpoint_timeout_s"):
        kw[key] = _number(s.get(key, getattr(FailsafeConfig, key)), f"failsafe.{key}", 0.0, 3600.0, strict=True)
    kw["nav_lost"] = _choice(s.get("nav_lost", FailsafeConfig.nav_lost), "failsafe.nav_lost", NAV_LOST_ACTIONS)
    kw["ascent_pitch_rad"] = _number(s.get("ascent_pitch_rad", FailsafeConfig.ascent_pitch_rad),
                                     "failsafe.ascent_pitch_rad", 0.0, 1.0, strict=True)
    kw["nav_reject_rate_hz"] = _number(s.get("nav_reject_rate_hz", FailsafeConfig.nav_reject_rate_hz),
                                       "failsafe.nav_reject_rate_hz", 0.0, 10000.0, strict=True)
    for key in ("setpoint_lost", "limit_exceeded", "controller_error", "overrun", "fence_action", "actuator_fault"):
        kw[key] = _choice(s.get(key, getattr(FailsafeConfig, key)), f"failsafe.{key}", FAILSAFE_ACTIONS)
    kw["gcs_lost"] = _choice(s.get("gcs_lost", "continue"), "failsafe.gcs_lost", ("continue", *FAILSAFE_ACTIONS))
    return FailsafeConfig(**kw)


def _state_dir(value: Any) -> Path:
    if value is None:
        return default_state_dir()
    if not isinstance(value, str) or not value:
        raise ConfigError(f"state_dir: expected a path or null, got {value!r}")
    return Path(value).expanduser()


def _scenario_name(value: Any) -> str | None:
    if value is None:
        return None
    from autopilot.world.scenarios import SCENARIOS

    if isinstance(value, str) and value.endswith((".yaml", ".yml")):  # a scenario file (auv-sim's, too)
        from autopilot.world.scenarios import load_scenario_yaml

        try:
            load_scenario_yaml(value)
        except OSError as exc:
            raise ConfigError(f"reference_scenario: cannot read {value!r}: {exc.strerror}") from None
        return value
    if value not in SCENARIOS:
        raise ConfigError(f"reference_scenario: expected one of {', '.join(SCENARIOS)}, a scenario YAML file "
                          f"or null, got {value!r}")
    return value
