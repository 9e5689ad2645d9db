"""The DroneCAN actuator profile: which ESC and servo each actuator is, and how a force becomes a command.

Config (``can.dronecan``, validated by :func:`parse_profile`; every key optional)::

    node_id: 10              # the autopilot's static node ID, 1-125
    node_name: org.auv.autopilot
    fin_rate_hz: 50.0        # ArrayCommand rate; RawCommand goes every control tick
    esc_timeout_s: 0.5       # an ESC silent (no esc.Status) this long: actuator fault
    esc_max_errors: 0        # error_count growth an ESC may report before it is a fault
    thrusters:               # layout order; default: ESC index = position, reversible if min_thrust < 0
      - {esc_index: 0, reversible: true, deadband_n: 5.0, curve: [[-12000, -1], [0, 0], [12000, 1]]}
    fins:                    # layout order; default actuator_id = position + 1 (ArduPilot, AP_Periph)
      - {actuator_id: 1}

``curve`` is the thrust curve: ``[thrust_N, command]`` points, thrust strictly increasing, command in
[-1, 1] (the fraction of the ESC's range, 8191 counts); between points the command is linear in the
thrust. Default: linear from ``min_thrust`` (-1) through 0 to ``max_thrust`` (+1).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from autopilot.core.params import ConfigError

from .messages import COMMAND_TYPE_UNITLESS, MAX_ACTUATORS, MAX_ESCS, RAW_COMMAND_MAX

DEFAULT_NODE_ID = 10
DEFAULT_NODE_NAME = "org.auv.autopilot"
_PROFILE_KEYS = ("node_id", "node_name", "fin_rate_hz", "esc_timeout_s", "esc_max_errors", "thrusters", "fins")
_THRUSTER_KEYS = ("esc_index", "reversible", "deadband_n", "curve")


@dataclass(frozen=True)
class EscChannel:
    """One thruster's ESC: its index in RawCommand, direction capability, deadband [N], thrust curve."""

    name: str
    esc_index: int
    reversible: bool
    deadband_n: float
    curve: tuple[tuple[float, float], ...]  #: (thrust [N], command fraction [-1, 1]), thrust increasing

    def command(self, thrust_n: float) -> int:
        """The RawCommand value for ``thrust_n`` [N]: 0 inside the deadband or for NaN, never below 0 on
        a one-way ESC, within [-8191, 8191]."""
        if not math.isfinite(thrust_n) or abs(thrust_n) < self.deadband_n or (thrust_n < 0 and not self.reversible):
            return 0
        x = _interp(thrust_n, self.curve)
        if not self.reversible and x < 0.0:
            return 0
        return int(round(max(-1.0, min(1.0, x)) * RAW_COMMAND_MAX))

    def thrust(self, command: int) -> float:
        """The inverse of :meth:`command` (what a perfect ESC of this curve produces) [N]."""
        x = max(-1.0, min(1.0, command / RAW_COMMAND_MAX))
        if not self.reversible and x < 0.0:
            x = 0.0
        return _interp(x, tuple((c, t) for t, c in self.curve))


@dataclass(frozen=True)
class ServoChannel:
    """One fin's servo: its actuator ID and travel [rad] (UNITLESS command = angle / max_angle)."""

    name: str
    actuator_id: int
    max_angle_rad: float

    def command(self, angle_rad: float) -> tuple[int, int, float]:
        x = angle_rad / self.max_angle_rad if math.isfinite(angle_rad) else 0.0
        return self.actuator_id, COMMAND_TYPE_UNITLESS, max(-1.0, min(1.0, x))

    def angle(self, unitless: float) -> float:
        return max(-1.0, min(1.0, unitless)) * self.max_angle_rad


@dataclass(frozen=True)
class DroneCanProfile:
    node_id: int = DEFAULT_NODE_ID
    node_name: str = DEFAULT_NODE_NAME
    fin_rate_hz: float = 50.0
    esc_timeout_s: float = 0.5
    esc_max_errors: int = 0
    escs: tuple[EscChannel, ...] = ()
    servos: tuple[ServoChannel, ...] = ()

    @property
    def n_esc_slots(self) -> int:
        """The length of RawCommand's cmd[]: up to the highest configured index (gaps stay 0)."""
        return 1 + max((e.esc_index for e in self.escs), default=-1)

    def raw_command(self, thrusts: Sequence[float]) -> list[int]:
        cmd = [0] * self.n_esc_slots
        for esc, thrust in zip(self.escs, thrusts):
            cmd[esc.esc_index] = esc.command(thrust)
        return cmd

    def array_command(self, fins: Sequence[float]) -> list[tuple[int, int, float]]:
        return [servo.command(angle) for servo, angle in zip(self.servos, fins)]


def _interp(x: float, points: Sequence[tuple[float, float]]) -> float:
    """Piecewise-linear ``y(x)`` through ``points`` (x increasing), held constant beyond the ends."""
    xs = [p[0] for p in points]
    if x <= xs[0]:
        return points[0][1]
    if x >= xs[-1]:
        return points[-1][1]
    i = bisect.bisect_right(xs, x)
    (x0, y0), (x1, y1) = points[i - 1], points[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


# --- config ------------------------------------------------------------------------------------------
def parse_profile(data: Mapping[str, Any] | None, layout, where: str = "can.dronecan") -> DroneCanProfile:
    """Validate ``can.dronecan`` against the actuator layout; ConfigError names the key."""
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    _no_unknown(data, _PROFILE_KEYS, where)
    node_id = _int(data.get("node_id", DEFAULT_NODE_ID), f"{where}.node_id", 1, 125)
    name = data.get("node_name", DEFAULT_NODE_NAME)
    if not isinstance(name, str) or not name or len(name) > 80 or not all(
            c.islower() or c.isdigit() or c in "._-" for c in name):
        raise ConfigError(f"{where}.node_name: expected 1-80 characters of a-z, 0-9, '.', '-', '_', got {name!r}")
    fin_rate = _num(data.get("fin_rate_hz", 50.0), f"{where}.fin_rate_hz", 0.0, 1000.0)
    timeout = _num(data.get("esc_timeout_s", 0.5), f"{where}.esc_timeout_s", 0.0, 60.0)
    max_err = _int(data.get("esc_max_errors", 0), f"{where}.esc_max_errors", 0, 2 ** 32 - 1)
    escs = _escs(data.get("thrusters"), layout, f"{where}.thrusters")
    servos = _servos(data.get("fins"), layout, f"{where}.fins")
    return DroneCanProfile(node_id, name, fin_rate, timeout, max_err, escs, servos)


def _escs(items, layout, where: str) -> tuple[EscChannel, ...]:
    items = _per_actuator(items, len(layout.thrusters), where)
    out = []
    for i, (t, item) in enumerate(zip(layout.thrusters, items)):
        w = f"{where}[{i}]"
        _no_unknown(item, _THRUSTER_KEYS, w)
        index = _int(item.get("esc_index", i), f"{w}.esc_index", 0, MAX_ESCS - 1)
        reversible = item.get("reversible", t.min_thrust < 0)
        if not isinstance(reversible, bool):
            raise ConfigError(f"{w}.reversible: expected true or false, got {reversible!r}")
        deadband = _num(item.get("deadband_n", 0.0), f"{w}.deadband_n", 0.0, 1e6, lo_ok=True)
        curve = _curve(item.get("curve"), t, f"{w}.curve")
        out.append(EscChannel(t.name, index, reversible, deadband, curve))
    used = [e.esc_index for e in out]
    dup = sorted({i for i in used if used.count(i) > 1})
    if dup:
        raise ConfigError(f"{where}: ESC index {dup[0]} given to two thrusters")
    return tuple(out)


def _curve(points, thruster, where: str) -> tuple[tuple[float, float], ...]:
    if points is None:
        pts = [(0.0, 0.0), (thruster.max_thrust, 1.0)] if thruster.max_thrust > 0 else [(0.0, 0.0), (1.0, 0.0)]
        if thruster.min_thrust < 0:
            pts.insert(0, (thruster.min_thrust, -1.0))
        return tuple(pts)
    if not isinstance(points, list) or len(points) < 2:
        raise ConfigError(f"{where}: expected a list of at least two [thrust_N, command] points")
    out = []
    for k, p in enumerate(points):
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise ConfigError(f"{where}[{k}]: expected [thrust_N, command], got {p!r}")
        out.append((_num(p[0], f"{where}[{k}][0]", None, None), _num(p[1], f"{where}[{k}][1]", -1.0, 1.0, lo_ok=True)))
        if k and out[k][0] <= out[k - 1][0]:
            raise ConfigError(f"{where}[{k}]: thrust must increase from point to point ({out[k][0]} after "
                              f"{out[k - 1][0]})")
        if k and out[k][1] < out[k - 1][1]:
            raise ConfigError(f"{where}[{k}]: command must not decrease as thrust increases")
    return tuple(out)


def _servos(items, layout, where: str) -> tuple[ServoChannel, ...]:
    items = _per_actuator(items, len(layout.fins), where)
    out = []
    for j, (f, item) in enumerate(zip(layout.fins, items)):
        _no_unknown(item, ("actuator_id",), f"{where}[{j}]")
        out.append(ServoChannel(f.name, _int(item.get("actuator_id", j + 1), f"{where}[{j}].actuator_id", 0, 255),
                                f.max_angle))
    if len(out) > MAX_ACTUATORS:
        raise ConfigError(f"{where}: at most {MAX_ACTUATORS} fins fit one ArrayCommand, got {len(out)}")
    ids = [s.actuator_id for s in out]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{where}: an actuator_id is given to two fins ({ids})")
    return tuple(out)


def _per_actuator(items, n: int, where: str) -> list[Mapping]:
    if items is None:
        return [{}] * n
    if not isinstance(items, list) or not all(isinstance(i, Mapping) for i in items):
        raise ConfigError(f"{where}: expected a list of mappings, one per actuator of the layout")
    if len(items) != n:
        raise ConfigError(f"{where}: {len(items)} entries for {n} actuators in the layout")
    return items


def _no_unknown(value: Mapping, allowed, where: str) -> None:
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (expected one of {', '.join(allowed)})")


def _int(v, where: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"{where}: expected an integer in [{lo}, {hi}], got {v!r}")
    return v


def _num(v, where: str, lo: float | None, hi: float | None, lo_ok: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")
    if lo is not None and (v < lo if lo_ok else v <= lo):
        raise ConfigError(f"{where}: must be {'>=' if lo_ok else '>'} {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise ConfigError(f"{where}: must be <= {hi}, got {v!r}")
    return float(v)
