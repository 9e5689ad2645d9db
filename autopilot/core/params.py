"""Vehicle parameters (Table A1 of Rezazadegan et al. 2015) and the 5-DOF state layout.

Three parameter sets are kept apart on purpose:

* ``nominal``: what the autopilot believes (vehicle configuration); the reference generator and the
  projection boxes use it.
* ``plant``: the simulated truth (may differ from nominal in a robustness study).
* initial estimates: what the adaptive law starts from (``estimate_factor`` x nominal by default).

All values are SI. ``VehicleParams.from_dict`` refuses a missing key, an unknown key, a non-number,
NaN/inf and non-positive values, naming the key in the message. Pure core: no file is read here;
``autopilot/vehicle_files.py`` loads YAML and passes the mapping in.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping

#: Order of the 10 plant states, used everywhere (CSV columns, FMU outputs, CAN nav frames).
STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
STATE_UNITS: tuple[str, ...] = ("m", "m", "m", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s")
X, Y, Z, THETA, PSI, U, V, W, Q, R = range(10)

#: Names of the three actuated generalized forces.
TORQUE_NAMES: tuple[str, ...] = ("tau_u", "tau_q", "tau_r")


class ConfigError(ValueError):
    """An invalid configuration value. The message names the offending key."""


def _finite_number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{key}: must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body + added-mass inertias, linear damping and pitch restoring moment.

    Defaults are Table A1 of the paper; ``G`` is from its eq. (37).
    """

    m11: float = 1116.0  #: surge mass incl. added mass [kg]
    m22: float = 2133.0  #: sway mass incl. added mass [kg]
    m33: float = 2133.0  #: heave mass incl. added mass [kg]
    m55: float = 4061.0  #: pitch inertia incl. added inertia [kg m^2]
    m66: float = 4061.0  #: yaw inertia incl. added inertia [kg m^2]
    d11: float = 25.5  #: linear surge damping [kg/s]
    d22: float = 138.0  #: linear sway damping [kg/s]
    d33: float = 138.0  #: linear heave damping [kg/s]
    d55: float = 490.0  #: linear pitch damping [kg m^2/s]
    d66: float = 490.0  #: linear yaw damping [kg m^2/s]
    G: float = 69.42  #: pitch restoring moment coefficient rho g nabla GM_L [N m]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = _finite_number(getattr(self, f.name), f.name)
            if value <= 0.0:
                raise ConfigError(f"{f.name}: must be > 0, got {value!r}")
            object.__setattr__(self, f.name, value)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "vehicle") -> "VehicleParams":
        """Build from a mapping; every key must be present (``where`` prefixes error messages)."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping of parameters, got {type(data).__name__}")
        names = cls.names()
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown parameter (expected one of {', '.join(names)})")
        missing = [n for n in names if n not in data]
        if missing:
            raise ConfigError(f"{where}.{missing[0]}: missing parameter")
        try:
            return cls(**{n: data[n] for n in names})
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def scaled(self, factor: float) -> "VehicleParams":
        """All parameters times ``factor`` (e.g. 0.4 for the paper's initial estimates)."""
        return VehicleParams(**{k: v * factor for k, v in self.to_dict().items()})


def state_from_sequence(values: Any, where: str = "state") -> tuple[float, ...]:
    """Validate a 10-element state ``[x y z theta psi u v w q r]`` (SI) and return it as floats."""
    if isinstance(values, Mapping):
        missing = [n for n in STATE_NAMES if n not in values]
        if missing:
            raise ConfigError(f"{where}.{missing[0]}: missing state")
        values = [values[n] for n in STATE_NAMES]
    values = list(values)
    if len(values) != 10:
        raise ConfigError(f"{where}: expected 10 states {' '.join(STATE_NAMES)}, got {len(values)}")
    return tuple(_finite_number(v, f"{where}.{n}") for v, n in zip(values, STATE_NAMES))
