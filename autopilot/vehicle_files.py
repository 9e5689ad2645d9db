"""Vehicle files: YAML on disk to the core's plain values, and back.

The core (``autopilot/core``) does no I/O: it builds :class:`VehicleParams` and
:class:`ActuatorLayout` from plain mappings (``from_dict``). This module, at the edge, reads the
files and hands the mappings in, so a file error and a value error both name the file and the key
(``v.yaml:actuators.thrusters[0].max_thrust: ...``).

A vehicle file (``autopilot/vehicles/NAME.yaml``, :func:`load_vehicle`) holds a whole vehicle: the
nominal model, the true plant and its actuators, the autopilot's layout, gains, guidance settings
and limits (docs/guides/adding-a-vehicle.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from autopilot.core.allocation import ActuatorLayout
from autopilot.core.controller import ControllerGains
from autopilot.core.guidance import GuidanceSettings
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.core.plant_actuators import PlantActuators


def read_yaml_section(path: str | Path, key: str | None = None) -> tuple[Any, str]:
    """A YAML file's content, or its sub-mapping ``key``, and the ``where`` prefix for error messages."""
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if key is None:
        return data, str(path)
    if not isinstance(data, Mapping) or key not in data:
        raise ConfigError(f"{path}: missing key {key!r}")
    return data[key], f"{path}:{key}"


def load_params_yaml(path: str | Path, key: str | None = None) -> VehicleParams:
    """Vehicle parameters [SI] from a YAML file, optionally from its sub-mapping ``key``."""
    data, where = read_yaml_section(path, key)
    return VehicleParams.from_dict(data, where=where)


def save_params_yaml(params: VehicleParams, path: str | Path) -> None:
    """Write ``params`` as a flat YAML mapping, in the order of the fields (what a reader expects)."""
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(params.to_dict(), fh, sort_keys=False)


def load_layout_yaml(path: str | Path, key: str | None = "actuators") -> ActuatorLayout:
    """An actuator layout from a YAML file (from its sub-mapping ``key`` if given)."""
    data, where = read_yaml_section(path, key)
    return ActuatorLayout.from_dict(data, where=where)


# --- vehicle files (autopilot/vehicles/NAME.yaml): a whole vehicle as data -----------------------------
#: The shipped vehicle files, found by name (``--vehicle remus100``).
VEHICLES_DIR = Path(__file__).resolve().parent / "vehicles"
#: The daemon config sections a vehicle file supplies (docs/guides/adding-a-vehicle.md).
VEHICLE_KEYS = ("name", "description", "nominal", "plant", "plant_actuators", "actuators", "controller", "guidance",
                "scenario_speed_mps", "limits")
CONTROLLER_KEYS = ("gains", "actuator_aware")
GUIDANCE_KEYS = ("cruise_speed_mps", "min_speed_mps", "lookahead_m", "k_psi", "r_max_radps", "theta_max_rad",
                 "loiter_radius_m", "approach_distance_m", "turn_radius_m")
LIMIT_KEYS = ("max_depth_m", "max_pitch_rad")
#: ``plant_actuators`` keys that are the thrusters' dynamics in the plant (plant_fmu.plant.ThrusterDynamics)
THRUSTER_KEYS = ("thruster_time_constant_s", "thruster_rate_limit")


@dataclass(frozen=True)
class Vehicle:
    """A vehicle file, checked: the nominal model, the true plant and its actuators, the layout,
    the controller's gains and options, the guidance settings, the scenarios' speed, the limits."""

    name: str
    description: str
    path: Path
    nominal: VehicleParams
    plant: VehicleParams
    plant_actuators: PlantActuators
    #: the plant's thruster lag [s] and rate limits (surge N/s, pitch and yaw N m/s); 0: none
    thruster_time_constant_s: float
    thruster_rate_limit: tuple[float, float, float]
    actuators: ActuatorLayout
    #: the gains the file sets; the others keep each tool's defaults (:attr:`gains` has them all)
    file_gains: dict[str, float]
    actuator_aware: bool | None  #: None: the tool's default
    guidance: dict[str, float]
    scenario_speed_mps: float | None
    limits: dict[str, float]

    @property
    def gains(self) -> ControllerGains:
        return ControllerGains.from_dict(self.file_gains)

    @property
    def has_plant_actuators(self) -> bool:
        """The plant needs the actuated model (fins, a thrust limit or buoyancy)."""
        return not self.plant_actuators.is_ideal

    def daemon_sections(self) -> dict[str, Any]:
        """The daemon config sections this vehicle supplies (under the user's own keys)."""
        ctl: dict[str, Any] = {"gains": dict(self.file_gains)}
        if self.actuator_aware is not None:
            ctl["actuator_aware"] = self.actuator_aware
        return {"vehicle": self.nominal.to_dict(), "actuators": self.actuators.to_dict(), "controller": ctl,
                "guidance": dict(self.guidance), "limits": dict(self.limits)}


def vehicle_names() -> list[str]:
    """The shipped vehicles (``autopilot/vehicles/*.yaml``)."""
    return sorted(p.stem for p in VEHICLES_DIR.glob("*.yaml"))


def vehicle_path(name_or_path: str | Path) -> Path:
    """The file of a shipped vehicle's name, or the path given (``.yaml``/``.yml``)."""
    text = str(name_or_path)
    if text in vehicle_names():
        return VEHICLES_DIR / f"{text}.yaml"
    path = Path(text).expanduser()
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path
    raise ConfigError(f"vehicle: unknown name or file {text!r} (shipped: {', '.join(vehicle_names())})")


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """A vehicle by name or file; every error names the file and the key."""
    path = vehicle_path(name_or_path)
    try:
        data, _ = read_yaml_section(path)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    return vehicle_from_dict(data, path)


def vehicle_from_dict(data: Any, path: Path) -> Vehicle:
    where = str(path)
    sec = _mapping(data, where, VEHICLE_KEYS, required=("nominal", "plant", "actuators"))
    pa = dict(_mapping(sec.get("plant_actuators") or {}, f"{where}:plant_actuators", None))
    tc, rates = _thruster_dynamics(pa, f"{where}:plant_actuators")
    ctl = _mapping(sec.get("controller") or {}, f"{where}:controller", CONTROLLER_KEYS)
    gains = _mapping(ctl.get("gains") or {}, f"{where}:controller.gains", None)
    aware = ctl.get("actuator_aware")
    if aware is not None and not isinstance(aware, bool):
        raise ConfigError(f"{where}:controller.actuator_aware: expected true, false or null, got {aware!r}")
    guidance = _numbers(sec.get("guidance") or {}, f"{where}:guidance", GUIDANCE_KEYS)
    limits = _numbers(sec.get("limits") or {}, f"{where}:limits", LIMIT_KEYS)
    speed = sec.get("scenario_speed_mps")
    if speed is not None and (isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 < speed < 100):
        raise ConfigError(f"{where}:scenario_speed_mps: expected a speed in (0, 100) m/s or null, got {speed!r}")
    layout = ActuatorLayout.from_dict(sec["actuators"], where=f"{where}:actuators")
    plant_actuators = PlantActuators.from_dict(pa, where=f"{where}:plant_actuators")
    _same_fins(layout, plant_actuators, where)
    vehicle = Vehicle(
        name=str(sec.get("name", path.stem)), description=str(sec.get("description", "")), path=path,
        nominal=VehicleParams.from_dict(sec["nominal"], where=f"{where}:nominal"),
        plant=VehicleParams.from_dict(sec["plant"], where=f"{where}:plant"),
        plant_actuators=plant_actuators, thruster_time_constant_s=tc, thruster_rate_limit=rates, actuators=layout,
        file_gains=dict(gains), actuator_aware=aware,
        guidance=guidance, scenario_speed_mps=None if speed is None else float(speed), limits=limits)
    ControllerGains.from_dict(gains, f"{where}:controller.gains")  # checked here, named by the file
    try:
        GuidanceSettings(**guidance)
    except ConfigError as exc:
        raise ConfigError(f"{where}:{exc}") from None
    return vehicle


def _mapping(data: Any, where: str, allowed: Sequence[str] | None, required: Sequence[str] = ()) -> Mapping:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    if allowed is not None:
        for k in data:
            if k not in allowed:
                raise ConfigError(f"{where}{'.' if ':' in where else ':'}{k}: unknown key "
                                  f"(expected one of {', '.join(allowed)})")
    for k in required:
        if k not in data:
            raise ConfigError(f"{where}:{k}: missing key")
    return data


def _numbers(data: Any, where: str, allowed: Sequence[str]) -> dict[str, float]:
    m = _mapping(data, where, allowed)
    out = {}
    for k, v in m.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or abs(v) == float("inf"):
            raise ConfigError(f"{where}.{k}: expected a finite number, got {v!r}")
        out[k] = float(v)
    return out


def _thruster_dynamics(pa: dict, where: str) -> tuple[float, tuple[float, float, float]]:
    """Pop the thrusters' lag and rate limits out of ``plant_actuators`` and check them."""
    tc = pa.pop("thruster_time_constant_s", 0.0)
    rates = pa.pop("thruster_rate_limit", [0.0, 0.0, 0.0])
    if isinstance(tc, bool) or not isinstance(tc, (int, float)) or not 0 <= tc < float("inf"):
        raise ConfigError(f"{where}.thruster_time_constant_s: expected a time >= 0 s, got {tc!r}")
    if (not isinstance(rates, Sequence) or isinstance(rates, str) or len(rates) != 3
            or not all(isinstance(r, (int, float)) and not isinstance(r, bool) and 0 <= r < float("inf")
                       for r in rates)):
        raise ConfigError(f"{where}.thruster_rate_limit: expected 3 rate limits >= 0 [surge, pitch, yaw], got {rates!r}")
    return float(tc), tuple(float(r) for r in rates)  # type: ignore[return-value]


def _same_fins(layout: ActuatorLayout, plant: PlantActuators, where: str) -> None:
    """The autopilot's fins and the plant's are the same fins, in the same order (command slots)."""
    ours, theirs = [f.name for f in layout.fins], [f.name for f in plant.fins]
    if ours != theirs:
        raise ConfigError(f"{where}:plant_actuators.fins: the fins {theirs} must be the actuators' fins {ours}, "
                          "in the same order")
