"""The ocean current of a simulation run: constant, or with a slow sinusoidal variation.

Convention: ``direction_deg`` is the direction the water flows *toward*, clockwise from north
(the oceanographic convention; a 0.3 m/s current at 90 deg pushes the vehicle east). The current
is horizontal (its down component is zero) and the same everywhere.

Slow variation (optional): speed and direction swing sinusoidally with one period,

    speed(t)     = speed_mps + speed_amplitude_mps * sin(2 pi t / period_s)
    direction(t) = direction_deg + direction_amplitude_deg * sin(2 pi t / period_s)

with ``period_s >= 60 s``. The plant's equations (relative velocity in the hydrodynamic terms,
ground velocity = relative + current in the kinematics) are exact for a current that is constant
in the NED frame; a time-varying one adds a force ``M_RB R^T dVc/dt`` they leave out. With a
period of a minute or more and amplitudes of tenths of a m/s that force is tens of newtons, under
1 % of what the default thrusters give, which is why the variation has to be slow (tidal and
inertial currents vary over hours).

The plant holds the current over a control period (zero-order hold), as it holds the forces.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import cos, pi, radians, sin
from typing import Any, Mapping

from autopilot.core.params import ConfigError

#: Shortest period of the slow variation [s] (see the module docstring).
MIN_VARIATION_PERIOD_S = 60.0


@dataclass(frozen=True)
class CurrentVariation:
    period_s: float
    speed_amplitude_mps: float = 0.0
    direction_amplitude_deg: float = 0.0


@dataclass(frozen=True)
class Current:
    """A horizontal ocean current; ``ned(t)`` is the water velocity (north, east, down) [m/s]."""

    speed_mps: float = 0.0
    direction_deg: float = 0.0  #: toward which the water flows, clockwise from north
    variation: CurrentVariation | None = None

    @property
    def is_zero(self) -> bool:
        return self.speed_mps == 0.0 and (self.variation is None or self.variation.speed_amplitude_mps == 0.0)

    def ned(self, t_s: float) -> tuple[float, float, float]:
        speed, direction = self.speed_mps, self.direction_deg
        var = self.variation
        if var is not None:
            phase = sin(2.0 * pi * t_s / var.period_s)
            speed += var.speed_amplitude_mps * phase
            direction += var.direction_amplitude_deg * phase
        a = radians(direction)
        return (speed * cos(a), speed * sin(a), 0.0)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"speed_mps": self.speed_mps, "direction_deg": self.direction_deg}
        if self.variation is not None:
            v = self.variation
            d["variation"] = {"period_s": v.period_s, "speed_amplitude_mps": v.speed_amplitude_mps,
                              "direction_amplitude_deg": v.direction_amplitude_deg}
        return d

    @classmethod
    def from_dict(cls, data: Any, where: str = "current") -> "Current":
        """From ``{speed_mps, direction_deg, variation: {period_s, speed_amplitude_mps,
        direction_amplitude_deg}}`` (``direction_deg`` and ``variation`` optional)."""
        _keys(data, where, ("speed_mps",), ("direction_deg", "variation"))
        speed = _number(data["speed_mps"], f"{where}.speed_mps", minimum=0.0)
        direction = _number(data.get("direction_deg", 0.0), f"{where}.direction_deg")
        variation = None
        if data.get("variation") is not None:
            vw = f"{where}.variation"
            v = data["variation"]
            _keys(v, vw, ("period_s",), ("speed_amplitude_mps", "direction_amplitude_deg"))
            period = _number(v["period_s"], f"{vw}.period_s", minimum=MIN_VARIATION_PERIOD_S)
            amp = _number(v.get("speed_amplitude_mps", 0.0), f"{vw}.speed_amplitude_mps", minimum=0.0)
            if amp > speed:
                raise ConfigError(f"{vw}.speed_amplitude_mps: must be <= speed_mps ({speed}), got {amp}")
            variation = CurrentVariation(period, amp, _number(v.get("direction_amplitude_deg", 0.0),
                                                               f"{vw}.direction_amplitude_deg", minimum=0.0))
        return cls(speed, direction, variation)

    @classmethod
    def parse(cls, text: str) -> "Current":
        """``SPEED[@DIRECTION_DEG]``, e.g. ``0.3@90`` (0.3 m/s toward the east)."""
        speed, _, direction = text.partition("@")
        try:
            data = {"speed_mps": float(speed), "direction_deg": float(direction) if direction else 0.0}
        except ValueError:
            raise ConfigError(f"--current {text!r}: expected SPEED[@DIRECTION_DEG], e.g. 0.3@90") from None
        return cls.from_dict(data, where=f"--current {text!r}")


NO_CURRENT = Current()


def _keys(data: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...]) -> None:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping")
    for k in data:
        if k not in required + optional:
            raise ConfigError(f"{where}.{k}: unknown key (expected one of {', '.join(required + optional)})")
    for k in required:
        if k not in data:
            raise ConfigError(f"{where}.{k}: missing key")


def _number(value: Any, key: str, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (abs(value) < float("inf")):
        raise ConfigError(f"{key}: must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{key}: must be >= {minimum}, got {value!r}")
    return float(value)
