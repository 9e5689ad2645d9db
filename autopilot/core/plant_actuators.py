"""The true plant's actuators beyond ideal forces: fins with stall and servos, a propeller, net buoyancy.

This is what the *simulated vehicle* does with the commands (the truth of a simulation), kept apart
from :class:`autopilot.core.allocation.ActuatorLayout`, which is what the *autopilot* believes about
its actuators. The compiled plant (``autopilot/core/law/plant.py``) and the plant FMU
(``plant_fmu/model.c``) read it as rows of numbers (:meth:`PlantActuators.rows`,
:meth:`PlantActuators.fmu_values`).

Per fin ``k`` (body frame, SNAME: x forward, y starboard, z down), at ``x_m`` on the hull axis with a
lift direction ``(0, ly, lz)`` (unit, the force of a positive deflection), planform ``area_m2``,
lift slope ``lift_slope_per_rad`` and travel ``+-max_angle_rad``:

* servo: the command is clipped to the travel, the deflection follows it through a first-order lag
  ``servo_time_constant_s`` and changes by at most ``servo_rate_limit_radps`` (0: none);
* lift ``L = 1/2 rho area C_La u|u| (s(delta + a) - s(a))``, ``a`` the flow angle the hull's motion
  makes at the fin (``atan2(-(ly (v + x r) + lz (w - x q)), |u|)``) and ``s`` the normalised lift
  curve: ``s(alpha) = alpha`` without stall (``stall_angle_rad`` 0); with stall the blend of
  Beard & McLain (*Small Unmanned Aircraft*, 2012, eq. 4.10) between the linear lift and the
  flat-plate normal-force lift ``C_N90 sin(alpha) cos(alpha) / C_La`` beyond the stall angle
  (sharpness ``stall_sharpness_per_rad``). Below stall the lift is the linear ``C_La delta``: the
  linear part of the lift the hull's motion makes is already in the model's damping (``d55``,
  ``d66``), so only the deflection's increment is added;
* moment about the origin: pitch ``M = -x lz L``, yaw ``N = x ly L``. The fins' sway and heave
  forces are dropped, as the diagonal 5-DOF model drops them (docs/vehicles/remus100.md).

The propeller: the surge force is limited to ``+-thrust_max_n`` (0: none) before the thrusters'
lag and rate limit. ``net_buoyancy_n`` = B - W [N] (> 0 floats): heave force ``-(B - W) cos(theta)``,
surge force ``(B - W) sin(theta)``. Pure core: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .params import ConfigError, _finite_number

#: The plant FMU's fin slots (``plant_fmu/model.h``: fin1 ... fin4).
MAX_FINS = 4
#: Columns of a fin row (``law.plant`` F_* columns) and of the settings row (``law.plant`` A_*).
FIN_KEYS = ("x_m", "lift_direction", "area_m2", "lift_slope_per_rad", "max_angle_rad")
SETTINGS_KEYS = ("water_density_kgpm3", "stall_angle_rad", "stall_sharpness_per_rad", "normal_coefficient",
                 "servo_time_constant_s", "servo_rate_limit_radps", "thrust_max_n", "net_buoyancy_n")


def _number(data: Mapping, key: str, where: str, lo: float | None = None, hi: float | None = None,
            strict: bool = False) -> float:
    if key not in data:
        raise ConfigError(f"{where}.{key}: missing key")
    v = _finite_number(data[key], f"{where}.{key}")
    if lo is not None and (v <= lo if strict else v < lo):
        raise ConfigError(f"{where}.{key}: must be {'>' if strict else '>='} {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise ConfigError(f"{where}.{key}: must be <= {hi}, got {v!r}")
    return v


def _keys(data: Any, where: str, allowed: Sequence[str]) -> Mapping:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{where}.{k}: unknown key (expected one of {', '.join(allowed)})")
    return data


@dataclass(frozen=True)
class PlantFin:
    name: str
    x_m: float  #: position on the hull axis [m] (aft: negative)
    ly: float  #: lift direction of a positive deflection, y component (unit with lz)
    lz: float
    area_m2: float  #: planform area [m^2]
    lift_slope_per_rad: float  #: C_La [1/rad]
    max_angle_rad: float  #: travel, symmetric [rad]

    @classmethod
    def from_dict(cls, data: Any, where: str) -> "PlantFin":
        _keys(data, where, ("name", *FIN_KEYS))
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name: expected a non-empty string")
        d = data.get("lift_direction")
        if isinstance(d, (str, bytes)) or not isinstance(d, Sequence) or len(d) != 3:
            raise ConfigError(f"{where}.lift_direction: expected a list of 3 numbers [x, y, z]")
        lx, ly, lz = (_finite_number(c, f"{where}.lift_direction[{i}]") for i, c in enumerate(d))
        n = math.hypot(ly, lz)
        if lx != 0.0 or n < 1e-9:
            raise ConfigError(f"{where}.lift_direction: must lie in the y-z plane (x = 0) and be non-zero")
        return cls(name, _number(data, "x_m", where), ly / n, lz / n,
                   _number(data, "area_m2", where, 0.0, strict=True),
                   _number(data, "lift_slope_per_rad", where, 0.0, strict=True),
                   _number(data, "max_angle_rad", where, 0.0, 1.0, strict=True))

    def lift_coefficient(self, rho: float) -> float:
        """``1/2 rho area C_La`` [N / (rad (m/s)^2)]: the allocation's ``lift_coefficient``."""
        return 0.5 * rho * self.area_m2 * self.lift_slope_per_rad


@dataclass(frozen=True)
class PlantActuators:
    """Fins, their servos and stall, the propeller's limit and the net buoyancy (module docstring)."""

    fins: tuple[PlantFin, ...] = ()
    water_density_kgpm3: float = 1025.0
    stall_angle_rad: float = 0.0  #: 0: no stall (linear lift over the whole travel)
    stall_sharpness_per_rad: float = 50.0  #: M of the blend: how fast the lift falls past the stall angle
    normal_coefficient: float = 1.2  #: C_N90 of the flat-plate lift beyond stall
    servo_time_constant_s: float = 0.0  #: 0: none
    servo_rate_limit_radps: float = 0.0  #: 0: none
    thrust_max_n: float = 0.0  #: largest |surge force| [N]; 0: no limit
    net_buoyancy_n: float = 0.0  #: B - W [N]

    def __post_init__(self) -> None:
        if len(self.fins) > MAX_FINS:
            raise ConfigError(f"fins: at most {MAX_FINS} fins (the plant FMU's slots), got {len(self.fins)}")

    @property
    def is_ideal(self) -> bool:
        """No fin, no propeller limit, no buoyancy: the plant of the paper vehicle, bit for bit."""
        return not self.fins and self.thrust_max_n == 0.0 and self.net_buoyancy_n == 0.0

    @classmethod
    def from_dict(cls, data: Any, where: str = "plant_actuators") -> "PlantActuators":
        """From ``{fins: [...], water_density_kgpm3: ..., ...}``; every settings key is optional."""
        _keys(data, where, ("fins", *SETTINGS_KEYS))
        fins = data.get("fins") or []
        if isinstance(fins, (str, bytes)) or not isinstance(fins, Sequence):
            raise ConfigError(f"{where}.fins: expected a list")
        if len(fins) > MAX_FINS:
            raise ConfigError(f"{where}.fins: at most {MAX_FINS} fins, got {len(fins)}")
        kw: dict[str, Any] = {"fins": tuple(PlantFin.from_dict(f, f"{where}.fins[{i}]") for i, f in enumerate(fins))}
        bounds = {"water_density_kgpm3": (0.0, None, True), "stall_angle_rad": (0.0, 1.5, False),
                  "stall_sharpness_per_rad": (0.0, 200.0, True), "normal_coefficient": (0.0, 3.0, False),
                  "servo_time_constant_s": (0.0, None, False), "servo_rate_limit_radps": (0.0, None, False),
                  "thrust_max_n": (0.0, None, False), "net_buoyancy_n": (None, None, False)}
        for key, (lo, hi, strict) in bounds.items():
            if key in data:
                kw[key] = _number(data, key, where, lo, hi, strict)
        return cls(**kw)

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """``(fins, settings)`` as the compiled plant reads them: an (n, 6) array of ``x, ly, lz,
        1/2 rho area C_La, C_La, max angle`` per fin and the settings row (``law.plant`` A_*)."""
        rho = self.water_density_kgpm3
        fins = np.array([[f.x_m, f.ly, f.lz, f.lift_coefficient(rho), f.lift_slope_per_rad, f.max_angle_rad]
                         for f in self.fins], dtype=np.float64).reshape(len(self.fins), 6)
        settings = np.array([self.stall_angle_rad, self.stall_sharpness_per_rad, self.normal_coefficient,
                             self.servo_time_constant_s, self.servo_rate_limit_radps, self.thrust_max_n,
                             self.net_buoyancy_n], dtype=np.float64)
        return fins, settings

    def fmu_values(self) -> dict[str, float]:
        """The plant FMU's parameters of these actuators (unused fin slots keep area 0: no fin)."""
        out = {"rho": self.water_density_kgpm3, "fin_stall_angle": self.stall_angle_rad,
               "fin_stall_sharpness": self.stall_sharpness_per_rad, "fin_normal_coefficient": self.normal_coefficient,
               "fin_time_constant": self.servo_time_constant_s, "fin_rate_limit": self.servo_rate_limit_radps,
               "thrust_max_u": self.thrust_max_n, "net_buoyancy": self.net_buoyancy_n}
        for k, f in enumerate(self.fins, start=1):
            out.update({f"fin{k}_x": f.x_m, f"fin{k}_ly": f.ly, f"fin{k}_lz": f.lz, f"fin{k}_area": f.area_m2,
                        f"fin{k}_lift_slope": f.lift_slope_per_rad, f"fin{k}_max_angle": f.max_angle_rad})
        return {k: float(v) for k, v in out.items()}
