"""One campaign run, end to end: its sampled inputs -> the harness's arguments -> one result row.

``fly_chunk(spec, run_ids)`` is the unit of work the executor hands to a Dask worker. It flies
the chunk's runs together with the batched simulator (:mod:`autopilot.sim.batch`, one compiled
loop), whose metrics equal those of the ordinary in-process harness
(:func:`autopilot.sim.harness.run_scenario`) bit for bit; a run the batched simulator does not
cover, or whose controller raises, is flown alone by the harness. The row's ``simulator`` column
says which one flew it (``batch`` or ``scalar``).
``replay`` calls :func:`run_arguments` too, so a replayed run is the campaign's run.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import Any

from autopilot.core.controller import ControllerGains, true_parameter_vectors
from autopilot.core.params import PSI, X, Y, Z, VehicleParams
from autopilot.sim import batch, navigation_errors
from autopilot.sim.harness import STEADY_FRACTION, run_scenario
from autopilot.sim.navigation_errors import NavErrorModel, NavigationErrors, SignalErrors
from autopilot.sim.ocean import Current
from autopilot.sim.scenarios import Scenario

from .scenario import base_scenario
from .spec import GROUP_INPUTS, CampaignSpec

#: The metrics of a row, in column order (issue 10); all floats but ``converged`` and ``failure``.
METRICS = ("settle_time_1m_s", "settle_time_0p1m_s", "final_position_error_m", "steady_error_m",
           "peak_tau_u_N", "peak_tau_q_Nm", "peak_tau_r_Nm", "estimate_ratio_min", "estimate_ratio_max",
           # issue 19: the settle time to the campaign's converged_below_m, and the navigation error's own
           # size (rms, last 20 %; None without nav errors), so a steady error can be told from the sensors'
           "settle_time_converged_s", "nav_position_error_rms_m",
           # the steps the compiled loop left to Python (the active-set allocation; a scalar run: all)
           "steps_in_python")
#: the metrics that say which loop flew a run, not what the flight did (two loops differ in them)
LOOP_METRICS = ("steps_in_python",)
#: the metrics of the flight itself, equal whichever loop flew it
FLIGHT_METRICS = tuple(m for m in METRICS if m not in LOOP_METRICS)
def run_arguments(spec: CampaignSpec, run_id: int) -> dict[str, Any]:
    """The keyword arguments of ``run_scenario`` for run ``run_id`` (raises if an input is impossible)."""
    inputs = spec.sample(run_id)
    sc = base_scenario(spec)
    sc = replace(sc, plant=true_plant(sc.plant, inputs), vehicle_initial_state=start_state(sc, inputs))
    limits = bool(inputs.get("actuator_limits", True))
    aware = limits if spec.actuator_aware == "auto" else spec.actuator_aware == "on"
    factor = inputs.get("estimate_factor", sc.estimate_factor)
    vehicle = vehicle_run_arguments(spec, limits)
    if spec.actuator_aware == "auto" and vehicle.get("actuator_aware") is not None:
        aware = vehicle["actuator_aware"]
    return {
        "scenario": sc,
        "controller": spec.controller_kind,
        "plant": spec.plant,
        "rate_hz": spec.rate_hz,
        "duration": spec.duration_s,
        "estimate_factor": factor,
        "initial_estimates": initial_estimates(sc.nominal, factor, inputs),
        "gains": (ControllerGains.from_dict({**vehicle.get("file_gains", {}), **spec.gains}, "controller.gains")
                  if spec.gains or vehicle else None),
        "current": run_current(sc.current, inputs, spec.current_variation),
        "actuator_limits": limits,
        "nav_errors": run_nav_errors(spec, inputs, spec.run_seed(run_id)),
        "current_compensation": spec.current_compensation,
        "actuator_aware": aware,
        "thrusters": run_thrusters(spec) if spec.thrusters is not None or not vehicle else vehicle["thrusters"],
        "converged_below_m": spec.converged_below_m,
        **({"layout": vehicle["layout"], "plant_actuators": vehicle["plant_actuators"]} if vehicle else {}),
    }


def vehicle_run_arguments(spec: CampaignSpec, limits: bool) -> dict[str, Any]:
    """What the campaign's vehicle file gives every run (nothing without one; its scenario: base_scenario)."""
    if spec.vehicle is None:
        return {}
    from autopilot.sim.vehicle_runs import vehicle_arguments
    from autopilot.vehicle_files import load_vehicle

    v = load_vehicle(spec.vehicle)
    return {**vehicle_arguments(v, limits), "file_gains": v.file_gains}


def run_thrusters(spec: CampaignSpec):
    """The campaign's thruster dynamics (None: none)."""
    if spec.thrusters is None:
        return None
    from plant_fmu.plant import ThrusterDynamics

    return ThrusterDynamics(spec.thrusters["time_constant_s"], tuple(spec.thrusters["rate_limit"]))


def true_plant(plant: VehicleParams, inputs: dict[str, Any]) -> VehicleParams:
    """The scenario's plant with each sampled factor applied (``VehicleParams`` refuses NaN / <= 0)."""
    prefix = GROUP_INPUTS["plant_factors"][1]
    factors = {n: inputs[prefix + n] for n in VehicleParams.names() if prefix + n in inputs}
    return replace(plant, **{n: getattr(plant, n) * f for n, f in factors.items()}) if factors else plant


def start_state(sc: Scenario, inputs: dict[str, Any]) -> tuple[float, ...]:
    """The vehicle's initial state moved by the sampled offset [m, NED] and heading error [deg]."""
    s = list(sc.vehicle_initial_state)
    s[X] += inputs.get("offset_north_m", 0.0)
    s[Y] += inputs.get("offset_east_m", 0.0)
    s[Z] += inputs.get("offset_down_m", 0.0)
    s[PSI] += math.radians(inputs.get("heading_error_deg", 0.0))
    return tuple(s)


def initial_estimates(nominal: VehicleParams, factor: float, inputs: dict[str, Any]) -> list[list[float]] | None:
    """Per-estimate starting values: each estimate's own factor, else the common one (None: all common)."""
    prefix = GROUP_INPUTS["estimate_factors"][1]
    if not any(k.startswith(prefix) for k in inputs):
        return None
    from autopilot.core.controller import PITCH_PARAMS, SURGE_PARAMS, YAW_PARAMS

    names = (SURGE_PARAMS, PITCH_PARAMS, YAW_PARAMS)
    return [[inputs.get(prefix + n, factor) * t for n, t in zip(ns, vec)]
            for ns, vec in zip(names, true_parameter_vectors(nominal))]


def run_current(scenario_current: Current, inputs: dict[str, Any], variation=None) -> Current | None:
    """The sampled current (speed and direction default to the scenario's), varying slowly with
    the campaign's ``current_variation``; None: the scenario's."""
    if "current_speed_mps" not in inputs and "current_direction_deg" not in inputs and variation is None:
        return None
    speed = inputs.get("current_speed_mps", scenario_current.speed_mps)
    direction = inputs.get("current_direction_deg", scenario_current.direction_deg)
    data: dict[str, Any] = {"speed_mps": speed, "direction_deg": direction}
    if variation is not None:
        data["variation"] = {"period_s": variation["period_s"],
                             "speed_amplitude_mps": variation["speed_amplitude_fraction"] * speed,
                             "direction_amplitude_deg": variation["direction_amplitude_deg"]}
    return Current.from_dict(data, "inputs.current")


def run_nav_errors(spec: CampaignSpec, inputs: dict[str, Any], seed: int) -> NavigationErrors | None:
    """The base model with each sampled white-noise sigma in place of its signal's ``noise``."""
    model = _base_nav_model(spec.nav_model)
    prefix = GROUP_INPUTS["nav_sigma"][1]
    sigmas = {k[len(prefix):]: v for k, v in inputs.items() if k.startswith(prefix)}
    if model is None and not sigmas:
        return None
    from autopilot.core.params import STATE_NAMES

    signals = model.signals if model is not None else (SignalErrors(),) * len(STATE_NAMES)
    signals = tuple(replace(s, noise=sigmas[n]) if n in sigmas else s for n, s in zip(STATE_NAMES, signals))
    if any(not (s.noise >= 0) for s in signals):
        raise ValueError(f"nav_sigma: a sigma must be >= 0, got {sigmas}")
    return NavigationErrors(NavErrorModel(signals, model.name if model else "campaign"), seed)


@functools.lru_cache(maxsize=8)
def _base_nav_model(choice: str) -> NavErrorModel | None:
    """The campaign's base navigation model, read once per process (a frozen model; reading the
    YAML took 56 ms, as long as a third of a 200 s run's flight)."""
    return navigation_errors.load_model(choice)


def row_metrics(summary: dict[str, Any], spec: CampaignSpec | None = None) -> dict[str, Any]:
    """The row's metrics from a harness summary; a non-finite figure is a failure. ``spec``: the
    campaign's convergence criteria (None: 0.1 m and no 1-m deadline)."""
    out: dict[str, Any] = {k: summary.get(k) for k in METRICS}
    bad = [k for k in ("final_position_error_m", "steady_error_m", "peak_tau_u_N", "peak_tau_q_Nm", "peak_tau_r_Nm")
           if out[k] is None or not math.isfinite(out[k])]
    out["failure"] = f"non-finite {', '.join(bad)}" if bad else ""
    deadline = spec.converged_within_1m_by_s if spec is not None else None
    settle = out["settle_time_converged_s"] if "settle_time_converged_s" in summary else out["settle_time_0p1m_s"]
    out["converged"] = not bad and converged(settle, summary["duration_s"], out["settle_time_1m_s"], deadline)
    return out


def converged(settle_time_s: float | None, duration_s: float, settle_time_1m_s: float | None = None,
              within_1m_by_s: float | None = None) -> bool:
    """Below the campaign's bound (``settle_time_s``: the time after which the true error stays
    below it) by the end and staying there: settled no later than the start of the last 20 % of
    the run (the window of ``steady_error_m``), so a run that only dips under it in its final
    seconds, with no evidence it stays, does not count; and, with ``within_1m_by_s``, within 1 m
    by that time."""
    if settle_time_s is None or settle_time_s > duration_s * (1.0 - STEADY_FRACTION):
        return False
    return within_1m_by_s is None or (settle_time_1m_s is not None and settle_time_1m_s <= within_1m_by_s)


def failed_metrics(exc: BaseException) -> dict[str, Any]:
    out: dict[str, Any] = {k: None for k in METRICS}
    out.update(converged=False, failure=f"{type(exc).__name__}: {exc}")
    return out


def fly_run(spec: CampaignSpec, run_id: int) -> dict[str, Any]:
    """One row, flown by the scalar harness: run id, its seed, every sampled input, the metrics.
    A run that raises is a row too."""
    row = _row_head(spec, run_id)
    try:
        res = run_scenario(**run_arguments(spec, run_id), record_estimates=True, simulator="scalar")
    except Exception as exc:  # noqa: BLE001 - any error of one run is that run's failure; the campaign goes on
        row.update(failed_metrics(exc))
        return row
    row.update(row_metrics(res.summary, spec))
    return row


def _row_head(spec: CampaignSpec, run_id: int) -> dict[str, Any]:
    return {"run_id": int(run_id), "seed": spec.run_seed(run_id), **spec.sample(run_id), "simulator": "scalar"}


def fly_chunk(spec: CampaignSpec, run_ids: list[int]) -> list[dict[str, Any]]:
    """The rows of a chunk of runs, in ``run_ids`` order (the executor's task): the runs the batched
    simulator covers flown together, the others (and any whose controller raises) one by one."""
    setups: dict[int, batch.RunSetup] = {}
    for i in run_ids:
        su = _batch_setup(spec, i)
        if su is not None:
            setups[i] = su
    outcomes = dict(zip(setups, batch.fly(list(setups.values()))[0]))
    rows = []
    for i in run_ids:
        out = outcomes.get(i)
        if out is None or (out.failed and out.error is None):
            rows.append(fly_run(spec, i))
            continue
        row = _row_head(spec, i)
        row.update(failed_metrics(out.error) if out.failed else row_metrics(out.summary, spec), simulator="batch")
        rows.append(row)
    return rows


def _batch_setup(spec: CampaignSpec, run_id: int) -> batch.RunSetup | None:
    """The run's batch setup; None if the batch does not cover it or its inputs raise (the scalar
    path then records the very error the harness raises)."""
    try:
        su = batch.prepare(**run_arguments(spec, run_id), record_estimates=True)
    except Exception:  # noqa: BLE001 - re-raised, with its row, by fly_run
        return None
    return su if isinstance(su, batch.RunSetup) else None
