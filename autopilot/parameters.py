"""The autopilot's tunable parameters: one table, one store.

The table (:data:`PARAMETERS`) is the single source of truth for every value a ground station may
read or change over MAVLink (PARAM protocol) and that the daemon reads at run time: controller gains,
guidance settings, limits and failsafe timeouts. Each entry has a MAVLink name (at most 16
characters), a default, an inclusive range, a unit and a one-line description.

:class:`ParameterStore` holds the current values. It is thread-safe: the MAVLink thread sets values,
the daemon's control tick reads them without taking a lock (the value dict is replaced, never mutated,
so a reader always sees a consistent snapshot). A set is refused, and the old value kept, when the
name is unknown, the value is not a finite number, is outside ``[min, max]`` or is not an integer for
an integer parameter. With a state directory the values are persisted atomically (temp file + fsync +
rename) to ``params.json`` on every accepted change and loaded back at start (values that are no longer
valid for the table are ignored, the default stays). A damaged ``params.json`` (not JSON, wrong
shape) is moved aside as ``params.json.corrupt-<UTC stamp>`` and described in ``corrupt``; the
defaults apply.

Subscribers (``subscribe(callback)``) are called as ``callback(name, value)`` after each accepted
change, in the thread that made the change; they must be quick and must not raise (exceptions are
swallowed so that a buggy subscriber cannot break the MAVLink link).
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Mapping

from autopilot.links.mavlink.storage import CorruptStateFile, atomic_write, load_checked  # noqa: F401


@dataclass(frozen=True)
class ParamDef:
    """One parameter: MAVLink id (<= 16 chars), default, inclusive range, unit, description."""

    name: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    integer: bool = False

    def check(self, value: object) -> float:
        """Return ``value`` as a float if it is acceptable, else raise :class:`ParamError`."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{self.name}: expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ParamError(f"{self.name}: value must be finite, got {v!r}")
        # Values arrive as float32 over MAVLink: allow a float32 rounding of the bounds.
        tol = 1e-6 * max(1.0, abs(self.min), abs(self.max))
        if v < self.min - tol or v > self.max + tol:
            raise ParamError(f"{self.name}: {v:g} outside [{self.min:g}, {self.max:g}] {self.unit}".rstrip())
        v = min(max(v, self.min), self.max)
        if self.integer:
            if abs(v - round(v)) > 1e-6:
                raise ParamError(f"{self.name}: must be an integer, got {v:g}")
            v = float(round(v))
        return v


class ParamError(ValueError):
    """A refused parameter read or write; the message names the parameter."""


def _p(name, default, lo, hi, unit, desc, integer=False) -> ParamDef:
    assert len(name) <= 16, name
    assert lo <= default <= hi, name
    return ParamDef(name, float(default), float(lo), float(hi), unit, desc, integer)


#: Every parameter, in the order the PARAM protocol lists them (index = position here).
PARAMETERS: tuple[ParamDef, ...] = (
    # Controller (saturated adaptive backstepping, controller-spec.md)
    _p("CTL_D0", 2.4, 0.01, 100.0, "m/s", "Along-track error gain d0 of the surge virtual control (paper 0.8)"),
    _p("CTL_D1", 0.6, 0.01, 0.95, "", "Yaw transformation gain d1 (bounds the heading excursion asin d1; paper 0.4)"),
    _p("CTL_D2", 0.4, 0.01, 0.95, "", "Pitch transformation gain d2 (bounds the pitch excursion asin d2)"),
    _p("CTL_C1", 2.0, 0.01, 100.0, "1/s", "Convergence rate c1 of z1 (yaw-rate virtual control)"),
    _p("CTL_C2", 2.0, 0.01, 100.0, "1/s", "Convergence rate c2 of z2 (pitch-rate virtual control)"),
    _p("CTL_RHO_U", 5.0, 0.01, 1000.0, "1/s", "Surge velocity-error feedback gain rho1"),
    _p("CTL_RHO_Q", 5.0, 0.01, 1000.0, "1/s", "Pitch-rate error feedback gain rho3"),
    _p("CTL_RHO_R", 5.0, 0.01, 1000.0, "1/s", "Yaw-rate error feedback gain rho2"),
    _p("CTL_GAMMA_A", 1e-3, 0.0, 10.0, "", "Adaptation gain gamma (0 disables adaptation)"),
    _p("CTL_RATE_HZ", 100.0, 10.0, 1000.0, "Hz", "Control loop rate", integer=True),
    # Guidance (virtual vehicle / line of sight)
    _p("GUI_CRUISE_SPD", 1.5, 0.1, 3.0, "m/s", "Cruise speed when the mission sets none"),
    _p("GUI_SPD_MAX", 2.5, 0.1, 5.0, "m/s", "Highest speed a mission or setpoint may ask for"),
    _p("GUI_LOOKAHEAD", 8.0, 0.5, 200.0, "m", "Line-of-sight lookahead distance"),
    _p("GUI_ACC_RAD", 4.0, 0.1, 100.0, "m", "Default waypoint acceptance radius"),
    _p("GUI_R_MAX", 0.12, 0.001, 2.0, "rad/s", "Highest reference yaw rate"),
    _p("GUI_THETA_MAX", 0.35, 0.01, 1.2, "rad", "Highest reference pitch angle"),
    _p("GUI_APPR_DIST", 1.0, 0.1, 50.0, "m", "How close a position setpoint is approached before circling it"),
    # Limits
    _p("LIM_DEPTH_MAX", 100.0, 0.0, 6000.0, "m", "Deepest depth allowed (missions and setpoints)"),
    _p("LIM_PITCH_MAX", 0.8, 0.05, 1.35, "rad", "Largest pitch angle before failsafe"),
    _p("LIM_RANGE_MAX", 20000.0, 1.0, 1.0e6, "m", "Largest horizontal distance from the origin"),
    # Failsafes
    _p("FS_NAV_TMO", 0.5, 0.01, 60.0, "s", "Navigation data timeout before failsafe"),
    _p("FS_GCS_TMO", 5.0, 0.1, 3600.0, "s", "Ground station heartbeat timeout"),
    _p("FS_SP_TMO", 1.0, 0.05, 60.0, "s", "Setpoint stream timeout (offboard)"),
    _p("FS_SP_ACTION", 0, 0, 2, "", "On setpoint timeout: 0 hold position, 1 surface, 2 return (rally point or "
       "origin)", integer=True),
    _p("FS_GCS_ACTION", 0, 0, 2, "", "On GCS loss: 0 continue, 1 surface, 2 return (rally point or origin)",
       integer=True),
    _p("FS_FENCE_ACT", 2, 0, 3, "", "On a geofence breach: 0 hold, 1 surface, 2 return (nearest rally point, "
       "else origin), 3 actuators off", integer=True),
)

_BY_NAME: dict[str, ParamDef] = {p.name: p for p in PARAMETERS}
assert len(_BY_NAME) == len(PARAMETERS)


def param_def(name: str) -> ParamDef:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ParamError(f"unknown parameter {name!r}") from None


def defaults() -> dict[str, float]:
    return {p.name: p.default for p in PARAMETERS}


Subscriber = Callable[[str, float], None]


class ParameterStore:
    """Current parameter values, validated, optionally persisted in ``state_dir/params.json``."""

    FILE_NAME = "params.json"

    def __init__(self, state_dir: Path | str | None = None, table: tuple[ParamDef, ...] = PARAMETERS):
        self._table = table
        self._defs = {p.name: p for p in table}
        self._index = {p.name: i for i, p in enumerate(table)}
        self._values: Mapping[str, float] = {p.name: p.default for p in table}
        self._lock = threading.Lock()
        self._subs: list[Subscriber] = []
        self._path = Path(state_dir) / self.FILE_NAME if state_dir is not None else None
        self.load_warnings: list[str] = []
        self.corrupt: CorruptStateFile | None = None  # a damaged params.json, moved aside
        if self._path is not None and self._path.exists():
            self._load()

    # -- reading (lock-free) ---------------------------------------------------------------------
    def get(self, name: str) -> float:
        """Current value of ``name`` (raises :class:`ParamError` if unknown)."""
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    __getitem__ = get

    def values(self) -> Mapping[str, float]:
        """A consistent snapshot of all values (do not mutate)."""
        return self._values

    def definitions(self) -> tuple[ParamDef, ...]:
        return self._table

    def definition(self, name: str) -> ParamDef:
        try:
            return self._defs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def index(self, name: str) -> int:
        return self._index[name]

    def __len__(self) -> int:
        return len(self._table)

    def __iter__(self) -> Iterator[str]:
        return iter(self._defs)

    def __contains__(self, name: object) -> bool:
        return name in self._defs

    # -- writing ---------------------------------------------------------------------------------
    def set(self, name: str, value: object) -> float:
        """Set ``name`` to ``value``; returns the stored value or raises :class:`ParamError`.

        On refusal nothing changes. On success the new table is persisted before subscribers run.
        """
        d = self.definition(name)
        v = d.check(value)
        with self._lock:
            old = self._values
            if old[name] == v:
                return v
            new = dict(old)
            new[name] = v
            if self._path is not None:
                self._save(new)
            self._values = new
            subs = list(self._subs)
        for cb in subs:
            try:
                cb(name, v)
            except Exception:  # noqa: BLE001 - a subscriber must not break the caller
                pass
        return v

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call ``callback(name, value)`` after each accepted change. Returns an unsubscribe function."""
        with self._lock:
            self._subs.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subs:
                    self._subs.remove(callback)

        return unsubscribe

    # -- persistence -----------------------------------------------------------------------------
    def _save(self, values: Mapping[str, float]) -> None:
        assert self._path is not None
        data = json.dumps({"format": "auv-params/1", "values": dict(values)}, indent=1, sort_keys=True)
        atomic_write(self._path, data.encode())

    def _load(self) -> None:
        assert self._path is not None
        try:
            stored = load_checked(self._path, _stored_values)
        except CorruptStateFile as e:
            self.corrupt = e
            self.load_warnings.append(f"{e}; using defaults")
            return
        except OSError as e:
            self.load_warnings.append(f"{self._path}: unreadable ({e}); using defaults")
            return
        if stored is None:
            return
        new = dict(self._values)
        for name, value in stored.items():
            d = self._defs.get(name)
            if d is None:
                self.load_warnings.append(f"{name}: no longer a parameter, ignored")
                continue
            try:
                new[name] = d.check(value)
            except ParamError as e:
                self.load_warnings.append(f"{e}; default kept")
        self._values = new


def _stored_values(raw) -> dict:
    """The ``values`` mapping of a params.json document (raises on any other shape)."""
    stored = raw["values"]
    if not isinstance(stored, dict):
        raise ValueError("values is not a mapping")
    return stored
