"""Named simulation scenarios (spec F, F.2, H) and scenario YAML files.

A scenario fixes: the vehicle's initial state, the plant (true) and nominal parameters, the
reference (its kind, settings and initial state), the duration and the initial-estimate factor.

YAML layout (every key but ``reference`` optional; defaults are the paper's)::

    name: my_run
    duration_s: 200
    estimate_factor: 0.4
    vehicle_initial_state: [x, y, z, theta, psi, u, v, w, q, r]
    plant: {m11: ..., ...}          # all 11 keys of VehicleParams
    nominal: {m11: ..., ...}
    current: {speed_mps: 0.3, direction_deg: 90}   # toward which it flows; see autopilot/sim/ocean.py
    reference:
      kind: paper | commanded | waypoints
      initial_state: [...]           # paper / commanded
      # paper: switch_time_s, cruise_speed_mps, curve_sign
      # commanded: speed_mps, pitch_rad, yaw_rate_radps, depth_schedule: [[t, z], ...]
      # waypoints: waypoints: [[n, e, d, radius], ...], guidance: {cruise_speed_mps: ...}
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import yaml

from autopilot.core.guidance import GuidanceSettings, Waypoint, WaypointGuidance
from autopilot.core.params import ConfigError, VehicleParams, state_from_sequence
from autopilot.core.reference import CommandedReferenceTorques, PaperReferenceTorques, VirtualVehicle

from .ocean import NO_CURRENT, Current

REFERENCE_KINDS = ("paper", "commanded", "waypoints")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    vehicle_initial_state: tuple[float, ...]
    reference_kind: str
    reference_settings: Mapping[str, Any]
    reference_initial_state: tuple[float, ...] | None = None
    duration_s: float = 250.0
    estimate_factor: float = 0.4
    plant: VehicleParams = field(default_factory=VehicleParams)
    nominal: VehicleParams = field(default_factory=VehicleParams)
    current: Current = NO_CURRENT

    def make_reference(self, max_step: float = 0.0025):
        """A fresh reference generator: anything with ``sample()`` and ``step(dt)``."""
        s = dict(self.reference_settings)
        if self.reference_kind == "paper":
            law = PaperReferenceTorques(**s)
            return VirtualVehicle(self.nominal, self.reference_initial_state, law, max_step)
        if self.reference_kind == "commanded":
            if "depth_schedule" in s and s["depth_schedule"] is not None:
                s["depth_schedule"] = tuple(tuple(float(v) for v in row) for row in s["depth_schedule"])
            law = CommandedReferenceTorques(**s)
            return VirtualVehicle(self.nominal, self.reference_initial_state, law, max_step)
        wps = [Waypoint(*row) for row in s.get("waypoints", [])]
        settings = GuidanceSettings(**s.get("guidance", {}))
        return WaypointGuidance(self.nominal, self.vehicle_initial_state, wps, settings, max_step)


_PAPER_SD0 = (0.0, 0.0, 40.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0)
_PAPER_S0 = (30.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

BOX_MISSION = (
    (25.0, 0.0, 5.0, 4.0), (75.0, 0.0, 10.0, 4.0), (75.0, 50.0, 15.0, 4.0),
    (25.0, 50.0, 10.0, 4.0), (25.0, 0.0, 5.0, 4.0),
)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("paper", "Paper eqs. (37)-(38): 103 m initial error, 10 -> 5 m/s, curve after 150 s",
                 _PAPER_S0, "paper", {}, _PAPER_SD0, 250.0),
        Scenario("paper_ud5", "Paper scenario with ud(0) = 5 m/s",
                 _PAPER_S0, "paper", {}, _PAPER_SD0[:5] + (5.0,) + _PAPER_SD0[6:], 250.0),
        Scenario("line", "Straight line at 2 m/s and 20 m depth (spec H)",
                 (-5.0, 8.0, 15.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 0.0), "commanded", {"speed_mps": 2.0},
                 (0.0, 0.0, 20.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0), 300.0),
        Scenario("helix", "Descending helix: 2 m/s, theta_c = -0.15 rad, r_c = 0.05 rad/s (spec H)",
                 (-8.0, 6.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0), "commanded",
                 {"speed_mps": 2.0, "pitch_rad": -0.15, "yaw_rate_radps": 0.05},
                 (0.0, 0.0, 10.0, -0.15, 0.0, 2.0, 0.0, 0.0, 0.0, 0.05), 400.0),
        Scenario("helix_offset", "Helix with a (30, 90, -40) m offset and a 90 deg heading error (spec H)",
                 (30.0, 90.0, 0.0, 0.0, 1.5707963267948966, 0.0, 0.0, 0.0, 0.0, 0.0), "commanded",
                 {"speed_mps": 2.0, "pitch_rad": -0.15, "yaw_rate_radps": 0.05},
                 (0.0, 0.0, 40.0, -0.15, 0.0, 2.0, 0.0, 0.0, 0.0, 0.05), 400.0),
        Scenario("depth_step", "Line at 2 m/s, depth command 10 m then 30 m from t = 100 s (spec H)",
                 (-3.0, 4.0, 8.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0), "commanded",
                 {"speed_mps": 2.0, "depth_schedule": ((0.0, 10.0), (100.0, 30.0))},
                 (0.0, 0.0, 10.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0), 400.0),
        Scenario("box_mission", "Waypoint guidance through a 3-D box at 1.5 m/s from rest at the surface (spec F.3)",
                 (0.0,) * 10, "waypoints", {"waypoints": BOX_MISSION, "guidance": {"cruise_speed_mps": 1.5}},
                 None, 300.0),
    )
}


def get_scenario(name_or_path: str) -> Scenario:
    """A named scenario, or one loaded from a YAML file path."""
    if name_or_path in SCENARIOS:
        return SCENARIOS[name_or_path]
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.exists():
        return load_scenario_yaml(path)
    raise ConfigError(f"scenario: unknown name or file {name_or_path!r} (named: {', '.join(SCENARIOS)})")


def load_scenario_yaml(path: str | Path) -> Scenario:
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    return scenario_from_dict(data, where=str(path))


def scenario_from_dict(data: Any, where: str = "scenario") -> Scenario:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping")
    known = {"name", "description", "duration_s", "estimate_factor", "vehicle_initial_state", "plant",
             "nominal", "reference", "current"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (expected one of {', '.join(sorted(known))})")
    ref = data.get("reference")
    if not isinstance(ref, Mapping):
        raise ConfigError(f"{where}.reference: missing or not a mapping")
    kind = ref.get("kind")
    if kind not in REFERENCE_KINDS:
        raise ConfigError(f"{where}.reference.kind: expected one of {', '.join(REFERENCE_KINDS)}, got {kind!r}")
    settings = {k: v for k, v in ref.items() if k not in ("kind", "initial_state")}
    base = SCENARIOS["paper"]
    sd0 = None
    if kind != "waypoints":
        if "initial_state" not in ref:
            raise ConfigError(f"{where}.reference.initial_state: missing")
        sd0 = state_from_sequence(ref["initial_state"], f"{where}.reference.initial_state")
    scenario = Scenario(
        name=str(data.get("name", Path(where).stem)),
        description=str(data.get("description", f"from {where}")),
        vehicle_initial_state=state_from_sequence(
            data.get("vehicle_initial_state", base.vehicle_initial_state), f"{where}.vehicle_initial_state"),
        reference_kind=kind,
        reference_settings=settings,
        reference_initial_state=sd0,
        duration_s=_positive(data.get("duration_s", base.duration_s), f"{where}.duration_s"),
        estimate_factor=_positive(data.get("estimate_factor", base.estimate_factor), f"{where}.estimate_factor"),
        plant=VehicleParams.from_dict(data["plant"], f"{where}.plant") if "plant" in data else VehicleParams(),
        nominal=VehicleParams.from_dict(data["nominal"], f"{where}.nominal") if "nominal" in data else VehicleParams(),
        current=Current.from_dict(data["current"], f"{where}.current") if data.get("current") is not None else NO_CURRENT,
    )
    try:
        scenario.make_reference()
    except TypeError as exc:
        raise ConfigError(f"{where}.reference: bad settings for kind {kind!r}: {exc}") from None
    return scenario


def _positive(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < float("inf")):
        raise ConfigError(f"{key}: must be a finite number > 0, got {value!r}")
    return float(value)


def on_vehicle(s: Scenario, vehicle) -> Scenario:
    """``s`` flown by ``vehicle`` (an :class:`autopilot.vehicle_files.Vehicle`): its nominal model and
    true plant; a waypoint run's guidance settings under the scenario's own; a commanded run at the
    vehicle's ``scenario_speed_mps`` (reference and settings) when the file gives one."""
    kw: dict = {"plant": vehicle.plant, "nominal": vehicle.nominal}
    settings = dict(s.reference_settings)
    if s.reference_kind == "waypoints":
        settings["guidance"] = {**vehicle.guidance, **settings.get("guidance", {})}
    speed = vehicle.scenario_speed_mps
    if s.reference_kind == "commanded" and speed is not None:
        settings["speed_mps"] = speed
        kw["reference_initial_state"] = s.reference_initial_state[:5] + (speed,) + s.reference_initial_state[6:]
    return replace(s, reference_settings=settings, **kw)


def with_overrides(s: Scenario, duration_s: float | None = None, estimate_factor: float | None = None,
                   current: Current | None = None) -> Scenario:
    kw: dict = {} if current is None else {"current": current}
    if duration_s is not None:
        kw["duration_s"] = _positive(duration_s, "duration")
    if estimate_factor is not None:
        kw["estimate_factor"] = _positive(estimate_factor, "estimate_factor")
    return replace(s, **kw)


