"""The campaign file: what to fly, how often, and the distributions the runs are drawn from.

YAML layout (only ``runs`` is required; errors name the key, e.g. ``inputs.current_speed_mps.uniform``)::

    name: default                 # used in the report
    runs: 24                      # run ids 0 .. runs-1 (``--runs`` overrides)
    seed: 1                       # campaign seed (``--seed`` overrides)
    vehicle: remus100             # a vehicle file (autopilot/vehicles/NAME.yaml or a path): its nominal
                                  # model, true plant, actuators, gains and guidance (default: the paper's)
    scenario: paper               # a named scenario (auv-sim scenarios) or a scenario YAML file ...
    mission: FILE                 # ... or a mission file (QGC WPL, .plan, YAML) flown by waypoint guidance
    duration_s: 30                # simulated time per run [s] (default: the scenario's)
    rate_hz: 100                  # control rate [Hz]
    plant: python                 # python | fmu
    chunk_size: 4                 # runs per Dask task (default: about 4 tasks per worker)
    nav_model: off                # base navigation errors: off | default | FILE.yaml
    thrusters: {time_constant_s: 0.1, rate_limit: [0, 0, 0]}  # thruster lag [s] and rate limits (default: none)
    current_variation: {period_s: 600, speed_amplitude_fraction: 0.2, direction_amplitude_deg: 20}
                                  # the drawn current varies slowly about its mean: speed by this
                                  # fraction of the drawn speed, direction by this much (default: steady)
    converged_below_m: 0.1        # "converged": within this of the reference [m], judged on the true
                                  # state, and staying there (from the last 20 % of the run on)
    converged_within_1m_by_s: 150 # ... and within 1 m by this time [s] (default: no such condition)
    baseline: paper               # also fly the paper's controller on the same draws (DIR/baseline-paper)
                                  # and compare the two (DIR/compare.html); default: none. ``pid``: the
                                  # PID baseline (docs/pid.md) into DIR/baseline-pid; a list flies each,
                                  # DIR/compare-NAME.html per baseline, compare.html the first
    controller:
      kind: saturated             # saturated | unsaturated | pid
      current_compensation: false
      actuator_aware: auto        # on | off | auto (on when the run's actuator limits are on)
      gains: {k1: ...}            # ControllerGains overrides
    inputs:                       # each one a distribution (below); leave one out for its default
      estimate_factor: {uniform: [0.4, 2.0]}           # initial estimates / nominal, all 22
      estimate_factors: {m11: {normal: [1.0, 0.1]}}    # per estimate (names as the controller's)
      plant_factors: {m11: {uniform: [0.8, 1.2]}}      # true plant / nominal, per parameter
      current_speed_mps: {uniform: [0, 0.3]}
      current_direction_deg: {uniform: [0, 360]}       # toward which the water flows
      offset_north_m: {uniform: [-30, 30]}             # initial position offset [m] (NED)
      offset_east_m: ...
      offset_down_m: ...
      heading_error_deg: {uniform: [-180, 180]}        # added to the initial heading
      nav_sigma: {x: {fixed: 0.01}, psi: ...}          # white-noise sigma per nav signal (SI)
      actuator_limits: {choice: [true, false]}

A distribution is a number (fixed) or one of ``{fixed: V}``, ``{uniform: [LOW, HIGH]}``,
``{normal: [MEAN, STD]}``, ``{choice: [V, ...]}``, ``{loguniform: [LOW, HIGH]}`` (LOW > 0).
``fixed`` and ``choice`` take any number, NaN too (``.nan``): a run with an impossible input
fails and the failure is recorded, which is how a campaign checks its own failure path.

Every value a run uses is drawn from its own generator seeded with
``SeedSequence([seed, run_id, crc32(input name)])``: it depends on the campaign seed, the run id
and the input's name alone, not on the other inputs, the chunking or the worker, so any subset
of runs reproduces.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from autopilot.core.controller import CONTROLLER_KINDS, PITCH_PARAMS, SURGE_PARAMS, YAW_PARAMS, ControllerGains
from autopilot.core.params import STATE_NAMES, ConfigError, VehicleParams

DISTRIBUTIONS = ("fixed", "uniform", "normal", "choice", "loguniform")
PLANTS = ("python", "fmu")
ESTIMATE_NAMES = tuple(dict.fromkeys(SURGE_PARAMS + PITCH_PARAMS + YAW_PARAMS))
SCALAR_INPUTS = ("estimate_factor", "current_speed_mps", "current_direction_deg", "offset_north_m",
                 "offset_east_m", "offset_down_m", "heading_error_deg", "actuator_limits")
#: inputs that are a mapping of name -> distribution, with the names allowed and the column prefix
GROUP_INPUTS = {
    "estimate_factors": (ESTIMATE_NAMES, "estimate_factor_"),
    "plant_factors": (VehicleParams.names(), "plant_factor_"),
    "nav_sigma": (STATE_NAMES, "nav_sigma_"),
}
TOP_KEYS = ("name", "description", "runs", "seed", "vehicle", "scenario", "mission", "duration_s", "rate_hz", "plant",
            "chunk_size", "nav_model", "controller", "inputs", "thrusters", "current_variation", "converged_below_m",
            "converged_within_1m_by_s", "baseline")
#: ``baseline:`` values: a second controller flown on the same draws
BASELINES = ("paper", "pid")
CONTROLLER_KEYS = ("kind", "current_compensation", "actuator_aware", "gains")


@dataclass(frozen=True)
class Distribution:
    kind: str
    args: tuple = ()

    def sample(self, rng: np.random.Generator):
        """One draw (a Python float or bool); the generator is the input's own."""
        a = self.args
        if self.kind == "fixed":
            return a[0]
        if self.kind == "choice":
            return a[int(rng.integers(len(a)))]
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))  # loguniform

    def to_yaml(self) -> Any:
        return {self.kind: list(self.args) if self.kind != "fixed" else self.args[0]}


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign file (see the module docstring); paths are absolute."""

    runs: int
    seed: int = 1
    name: str = "campaign"
    description: str = ""
    scenario: str | None = None
    mission: str | None = None
    duration_s: float | None = None
    rate_hz: float = 100.0
    plant: str = "python"
    chunk_size: int | None = None
    nav_model: str = "off"
    controller_kind: str = "saturated"
    current_compensation: bool = False
    actuator_aware: str = "auto"
    gains: Mapping[str, float] = field(default_factory=dict)
    #: column name -> distribution, in a fixed order (the results' input columns)
    inputs: Mapping[str, Distribution] = field(default_factory=dict)
    #: thruster dynamics of every run: {time_constant_s, rate_limit: [u, q, r]} (None: none)
    thrusters: Mapping[str, Any] | None = None
    #: the slow variation of every run's current: {period_s, speed_amplitude_mps, direction_amplitude_deg}
    current_variation: Mapping[str, float] | None = None
    converged_below_m: float = 0.1  #: the convergence bound [m] on the true position error
    converged_within_1m_by_s: float | None = None  #: and within 1 m by this time [s] (None: no condition)
    #: "paper" / "pid" (or a list of them): that controller flown on the same draws beside this one
    baseline: str | list[str] | None = None
    vehicle: str | None = None  #: a vehicle file's name or absolute path (None: the scenario's own, the paper's)

    def paper_baseline(self) -> "CampaignSpec":
        """The same campaign (same draws, same world) flown by the paper's controller: the saturated
        law with no current compensation, no pre-filter, no actuator awareness, default gains."""
        kw = asdict(self)
        kw.update(inputs=dict(self.inputs), name=f"{self.name} (paper's controller)", controller_kind="saturated",
                  current_compensation=False, actuator_aware="off", gains={}, baseline=None)
        return CampaignSpec(**kw)

    def pid_baseline(self) -> "CampaignSpec":
        """The same campaign (same draws, same world) flown by the PID baseline (docs/pid.md), aware
        of the actuators as this campaign is (its anti-windup reads the allocation)."""
        kw = asdict(self)
        kw.update(inputs=dict(self.inputs), name=f"{self.name} (PID baseline)", controller_kind="pid",
                  current_compensation=False, gains={}, baseline=None)
        return CampaignSpec(**kw)

    def baselines(self) -> tuple[str, ...]:
        """The baselines to fly beside this campaign, in order (none: empty)."""
        b = self.baseline
        return () if b is None else (b,) if isinstance(b, str) else tuple(b)

    def baseline_spec(self, name: str) -> "CampaignSpec":
        """The campaign flown by the baseline ``name`` (one of :data:`BASELINES`)."""
        return self.paper_baseline() if name == "paper" else self.pid_baseline()

    def with_overrides(self, runs: int | None = None, seed: int | None = None) -> "CampaignSpec":
        kw = asdict(self)
        kw["inputs"] = dict(self.inputs)
        if runs is not None:
            kw["runs"] = _count(runs, "--runs")
        if seed is not None:
            kw["seed"] = _integer(seed, "--seed")
        return CampaignSpec(**kw)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able, and read back by :func:`spec_from_stored` (DIR/campaign.json)."""
        d = asdict(self)
        d["inputs"] = {k: {"kind": v.kind, "args": list(v.args)} for k, v in self.inputs.items()}
        d["gains"] = dict(self.gains)
        return d

    def identity(self) -> dict[str, Any]:
        """What must match for a campaign directory to be resumed (everything but the run count)."""
        d = self.to_dict()
        d.pop("runs")
        return d

    def sample(self, run_id: int) -> dict[str, Any]:
        """The inputs of run ``run_id``: column name -> value, from (seed, run id, name) alone."""
        return {name: dist.sample(input_rng(self.seed, run_id, name)) for name, dist in self.inputs.items()}

    def run_seed(self, run_id: int) -> int:
        """The run's own seed (its navigation errors), from (seed, run id) alone."""
        return int(np.random.SeedSequence([self.seed, run_id]).generate_state(1, np.uint32)[0])


def input_rng(seed: int, run_id: int, name: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, run_id, zlib.crc32(name.encode())])))


def spec_from_stored(data: Mapping[str, Any]) -> CampaignSpec:
    kw = dict(data)
    kw["inputs"] = {k: Distribution(v["kind"], tuple(v["args"])) for k, v in data["inputs"].items()}
    return CampaignSpec(**kw)


# ---------------------------------------------------------------------------------------------- loading
def load_spec(path: str | Path) -> CampaignSpec:
    """Read and check a campaign file; a ``ConfigError`` names the file and the key."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not YAML ({exc})") from None
    try:
        return spec_from_dict(data, base_dir=path.parent)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def spec_from_dict(data: Any, base_dir: Path = Path(".")) -> CampaignSpec:
    if not isinstance(data, Mapping):
        raise ConfigError("expected a mapping at the top level")
    _known(data, TOP_KEYS, "")
    if "runs" not in data:
        raise ConfigError("runs: missing (how many runs the campaign flies)")
    if data.get("scenario") is not None and data.get("mission") is not None:
        raise ConfigError("mission: give a scenario or a mission, not both")
    kw: dict[str, Any] = {"runs": _count(data["runs"], "runs"), "seed": _integer(data.get("seed", 1), "seed")}
    kw["name"] = _text(data.get("name", "campaign"), "name")
    kw["description"] = _text(data.get("description", ""), "description")
    kw["scenario"] = _scenario_ref(data.get("scenario"), base_dir)
    if data.get("vehicle") is not None:
        kw["vehicle"] = _vehicle_ref(data["vehicle"], base_dir)
    kw["mission"] = _file(data["mission"], "mission", base_dir) if data.get("mission") is not None else None
    if data.get("duration_s") is not None:
        kw["duration_s"] = _positive(data["duration_s"], "duration_s")
    kw["rate_hz"] = _positive(data.get("rate_hz", 100.0), "rate_hz")
    kw["plant"] = _one_of(data.get("plant", "python"), PLANTS, "plant")
    if data.get("chunk_size") is not None:
        kw["chunk_size"] = _count(data["chunk_size"], "chunk_size")
    kw["nav_model"] = _nav_model(data.get("nav_model", "off"), base_dir)
    kw.update(_controller(data.get("controller") or {}))
    kw["inputs"] = _inputs(data.get("inputs") or {})
    kw["converged_below_m"] = _positive(data.get("converged_below_m", 0.1), "converged_below_m")
    if data.get("converged_within_1m_by_s") is not None:
        kw["converged_within_1m_by_s"] = _positive(data["converged_within_1m_by_s"], "converged_within_1m_by_s")
    if data.get("thrusters") is not None:
        kw["thrusters"] = _thrusters(data["thrusters"])
    if data.get("current_variation") is not None:
        kw["current_variation"] = _current_variation(data["current_variation"])
    if data.get("baseline") is not None:
        kw["baseline"] = _baseline(data["baseline"])
    spec = CampaignSpec(**kw)
    _check_scenario_loads(spec)
    return spec


def _baseline(value: Any) -> str | list[str]:
    """One baseline name, or a list of distinct ones (``baseline[i]`` named in an error)."""
    if not isinstance(value, list):
        return _one_of(value, BASELINES, "baseline")
    if not value:
        raise ConfigError("baseline: an empty list (leave the key out for no baseline)")
    names = [_one_of(v, BASELINES, f"baseline[{i}]") for i, v in enumerate(value)]
    if len(set(names)) != len(names):
        raise ConfigError(f"baseline: a baseline listed twice ({', '.join(names)})")
    return names


def _controller(data: Any) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ConfigError("controller: expected a mapping")
    _known(data, CONTROLLER_KEYS, "controller.")
    gains = data.get("gains") or {}
    ControllerGains.from_dict(gains, "controller.gains")  # refuses unknown / bad gains, naming them
    aware = data.get("actuator_aware", "auto")
    if isinstance(aware, bool):  # YAML reads on/off as booleans
        aware = "on" if aware else "off"
    return {
        "controller_kind": _one_of(data.get("kind", "saturated"), CONTROLLER_KINDS, "controller.kind"),
        "current_compensation": _boolean(data.get("current_compensation", False), "controller.current_compensation"),
        "actuator_aware": _one_of(aware, ("on", "off", "auto"), "controller.actuator_aware"),
        "gains": {str(k): float(v) for k, v in gains.items()},
    }


def _thrusters(data: Any) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ConfigError("thrusters: expected a mapping {time_constant_s, rate_limit: [u, q, r]}")
    _known(data, ("time_constant_s", "rate_limit"), "thrusters.")
    tc = float(data.get("time_constant_s", 0.0))
    rates = data.get("rate_limit", [0.0, 0.0, 0.0])
    if not (math.isfinite(tc) and tc >= 0.0):
        raise ConfigError(f"thrusters.time_constant_s: must be a finite number >= 0, got {tc!r}")
    if not (isinstance(rates, (list, tuple)) and len(rates) == 3):
        raise ConfigError(f"thrusters.rate_limit: expected 3 numbers (surge N/s, pitch, yaw N m/s), got {rates!r}")
    rate_limit = [_finite(v, "thrusters.rate_limit") for v in rates]
    if any(v < 0 for v in rate_limit):
        raise ConfigError(f"thrusters.rate_limit: must be >= 0, got {rates!r}")
    return {"time_constant_s": tc, "rate_limit": rate_limit}


def _current_variation(data: Any) -> dict[str, float]:
    from autopilot.sim.ocean import Current

    if not isinstance(data, Mapping):
        raise ConfigError("current_variation: expected a mapping {period_s, speed_amplitude_fraction, "
                          "direction_amplitude_deg}")
    _known(data, ("period_s", "speed_amplitude_fraction", "direction_amplitude_deg"), "current_variation.")
    fraction = _finite(data.get("speed_amplitude_fraction", 0.0), "current_variation.speed_amplitude_fraction")
    if not 0.0 <= fraction <= 1.0:
        raise ConfigError(f"current_variation.speed_amplitude_fraction: must be in [0, 1], got {fraction!r}")
    out = {"period_s": _positive(data.get("period_s"), "current_variation.period_s"),
           "speed_amplitude_fraction": fraction,
           "direction_amplitude_deg": _finite(data.get("direction_amplitude_deg", 0.0),
                                              "current_variation.direction_amplitude_deg")}
    Current.from_dict({"speed_mps": 1.0, "variation": {"period_s": out["period_s"], "speed_amplitude_mps": fraction,
                                                       "direction_amplitude_deg": out["direction_amplitude_deg"]}},
                      "current_variation")  # the ocean's own checks (the period's minimum), naming the key
    return out


def _inputs(data: Any) -> dict[str, Distribution]:
    if not isinstance(data, Mapping):
        raise ConfigError("inputs: expected a mapping of input name -> distribution")
    _known(data, SCALAR_INPUTS + tuple(GROUP_INPUTS), "inputs.")
    out: dict[str, Distribution] = {}
    for name in SCALAR_INPUTS:  # fixed order: the column order of the results
        if name in data:
            out[name] = parse_distribution(data[name], f"inputs.{name}", boolean=name == "actuator_limits")
    for group, (names, prefix) in GROUP_INPUTS.items():
        if group not in data:
            continue
        members = data[group]
        if not isinstance(members, Mapping) or not members:
            raise ConfigError(f"inputs.{group}: expected a mapping of {', '.join(names)} -> distribution")
        _known(members, names, f"inputs.{group}.")
        for n in names:
            if n in members:
                out[prefix + n] = parse_distribution(members[n], f"inputs.{group}.{n}")
    return out


def parse_distribution(value: Any, key: str, boolean: bool = False) -> Distribution:
    """A number (fixed) or ``{KIND: ARGS}``; ``boolean`` inputs take ``fixed`` / ``choice`` of true/false."""
    if not isinstance(value, Mapping):
        return Distribution("fixed", (_value(value, key, boolean),))
    if len(value) != 1:
        raise ConfigError(f"{key}: expected one of {', '.join(DISTRIBUTIONS)} as the only key, got {sorted(value)}")
    kind, args = next(iter(value.items()))
    where = f"{key}.{kind}"
    if kind not in DISTRIBUTIONS:
        raise ConfigError(f"{where}: unknown distribution (expected one of {', '.join(DISTRIBUTIONS)})")
    if kind == "fixed":
        return Distribution("fixed", (_value(args, where, boolean),))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ConfigError(f"{where}: expected a non-empty list of values")
        return Distribution("choice", tuple(_value(a, f"{where}[{i}]", boolean) for i, a in enumerate(args)))
    if boolean:
        raise ConfigError(f"{where}: a true/false input takes fixed or choice")
    if not isinstance(args, list) or len(args) != 2:
        raise ConfigError(f"{where}: expected a list of two numbers")
    a, b = (_finite(v, f"{where}[{i}]") for i, v in enumerate(args))
    if kind == "normal" and b < 0:
        raise ConfigError(f"{where}[1]: the standard deviation must be >= 0, got {b!r}")
    if kind in ("uniform", "loguniform") and not a <= b:
        raise ConfigError(f"{where}: expected [low, high] with low <= high, got {args!r}")
    if kind == "loguniform" and not a > 0:
        raise ConfigError(f"{where}[0]: loguniform needs low > 0, got {a!r}")
    return Distribution(kind, (a, b))


def _check_scenario_loads(spec: CampaignSpec) -> None:
    """Fail at load time, not in every run, when the scenario or mission cannot be built."""
    from .scenario import base_scenario

    base_scenario(spec)


# ---------------------------------------------------------------------------------------------- values
def _known(data: Mapping, allowed: tuple[str, ...], prefix: str) -> None:
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{prefix}{k}: unknown key (expected one of {', '.join(allowed)})")


def _value(v: Any, key: str, boolean: bool):
    if boolean:
        return _boolean(v, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {v!r}")
    return float(v)


def _finite(v: Any, key: str) -> float:
    v = _value(v, key, False)
    if not math.isfinite(v):
        raise ConfigError(f"{key}: must be finite, got {v!r}")
    return v


def _positive(v: Any, key: str) -> float:
    v = _finite(v, key)
    if not v > 0:
        raise ConfigError(f"{key}: must be > 0, got {v!r}")
    return v


def _integer(v: Any, key: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ConfigError(f"{key}: expected an integer >= 0, got {v!r}")
    return int(v)


def _count(v: Any, key: str) -> int:
    v = _integer(v, key)
    if v < 1:
        raise ConfigError(f"{key}: must be >= 1, got {v!r}")
    return v


def _boolean(v: Any, key: str) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{key}: expected true or false, got {v!r}")
    return v


def _text(v: Any, key: str) -> str:
    if not isinstance(v, str):
        raise ConfigError(f"{key}: expected text, got {v!r}")
    return v


def _one_of(v: Any, allowed: tuple[str, ...], key: str) -> str:
    if v not in allowed:
        raise ConfigError(f"{key}: expected one of {', '.join(allowed)}, got {v!r}")
    return v


def _file(v: Any, key: str, base_dir: Path) -> str:
    p = Path(_text(v, key))
    p = p if p.is_absolute() else (base_dir / p)
    if not p.is_file():
        raise ConfigError(f"{key}: no such file {str(v)!r}")
    return str(p.resolve())


def _vehicle_ref(v: Any, base_dir: Path) -> str:
    """A shipped vehicle's name, or a vehicle file (absolute), checked now (errors name its key)."""
    from autopilot.vehicle_files import load_vehicle, vehicle_names

    if not isinstance(v, str) or not v:
        raise ConfigError(f"vehicle: expected a vehicle name ({', '.join(vehicle_names())}) or a vehicle YAML file, "
                          f"got {v!r}")
    ref = v if v in vehicle_names() else _file(v, "vehicle", base_dir)
    try:
        load_vehicle(ref)
    except ConfigError as exc:
        raise ConfigError(str(exc) if str(exc).startswith("vehicle:") else f"vehicle: {exc}") from None
    return ref


def _scenario_ref(v: Any, base_dir: Path) -> str | None:
    from autopilot.sim.scenarios import SCENARIOS

    if v is None or v in SCENARIOS:
        return v
    if isinstance(v, str) and v.endswith((".yaml", ".yml")):
        return _file(v, "scenario", base_dir)
    raise ConfigError(f"scenario: expected a named scenario ({', '.join(SCENARIOS)}) or a scenario YAML file, got {v!r}")


def _nav_model(v: Any, base_dir: Path) -> str:
    if v is False or v in ("off", "default"):  # YAML reads a bare off as false
        return "off" if v is False else v
    return _file(v, "nav_model", base_dir)
