"""In-process closed-loop simulation: controller at the control rate (zero-order hold), plant by RK4.

``run_scenario`` is what ``auv-sim run --loop in-process`` and the benchmarks call. The plant is the
Python model (``plant="python"``) or the compiled FMU stepped through fmpy (``plant="fmu"``, a
standard co-simulation loop: set inputs, doStep, get outputs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from math import sqrt
from typing import Any

from autopilot.core.controller import AdaptiveController, ControllerGains
from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import STATE_NAMES, ConfigError
from autopilot.core.virtual_controls import wrap_angle

from .scenarios import Scenario, get_scenario, with_overrides

PLANTS = ("python", "fmu")

#: RK4 step of the reference generator [s]. The reference is a smooth trajectory with time constants
#: of seconds and its derivative is exact at every sample whatever the step, so one RK4 step per
#: 100 Hz control period moves it by < 1e-9 m from the 400 Hz integration of spec F (measured in
#: tests/test_core_scenarios.py) at a quarter of the cost.
REFERENCE_MAX_STEP_S = 0.01


@dataclass
class SimResult:
    """Time series (one entry per control step) and the summary of one run."""

    scenario: Scenario
    t: list[float] = field(default_factory=list)
    states: list[tuple[float, ...]] = field(default_factory=list)
    refs: list[tuple[float, ...]] = field(default_factory=list)
    taus: list[tuple[float, float, float]] = field(default_factory=list)
    ratios: list[list[float]] = field(default_factory=list)  #: 22 estimate ratios per step
    summary: dict[str, Any] = field(default_factory=dict)
    waypoint_events: list[tuple[float, str, int]] = field(default_factory=list)


def make_plant(kind: str, scenario: Scenario, max_step: float = 0.0025, fmi_version: int = 2):
    if kind == "python":
        return PythonPlant(scenario.plant, scenario.vehicle_initial_state, max_step)
    if kind == "fmu":
        from plant_fmu.plant import FmuPlant

        return FmuPlant(scenario.plant, scenario.vehicle_initial_state, max_step=max_step, fmi_version=fmi_version)
    raise ConfigError(f"plant: expected one of {', '.join(PLANTS)}, got {kind!r}")


def run_scenario(
    scenario: Scenario | str,
    controller: str = "saturated",
    plant: str = "python",
    rate_hz: float = 100.0,
    duration: float | None = None,
    estimate_factor: float | None = None,
    gains: ControllerGains | None = None,
    record_estimates: bool = True,
    progress=None,
    derivative_mode: str = "fast",
) -> SimResult:
    """Fly ``scenario`` in closed loop and return the time series and ``summary`` (SI units)."""
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    sc = with_overrides(sc, duration, estimate_factor)
    if not (rate_hz > 0):
        raise ConfigError(f"rate: must be > 0 Hz, got {rate_hz!r}")
    dt = 1.0 / rate_hz
    steps = int(round(sc.duration_s * rate_hz))
    ctrl = AdaptiveController(sc.nominal, gains, controller, sc.estimate_factor, derivative_mode=derivative_mode)
    reference = sc.make_reference(max_step=REFERENCE_MAX_STEP_S)
    vehicle = make_plant(plant, sc)
    res = SimResult(sc)
    ref = reference.sample()
    state = vehicle.state
    tracks_waypoints = hasattr(reference, "update_vehicle_progress")
    wall0 = time.perf_counter()
    try:
        for k in range(steps):
            t = k * dt
            out = ctrl.step(state, ref, dt)
            tau = (out.tau_u, out.tau_q, out.tau_r)
            res.t.append(t)
            res.states.append(state)
            res.refs.append(ref.sd)
            res.taus.append(tau)
            if record_estimates:
                res.ratios.append(ctrl.estimate_ratios())
            if tracks_waypoints:
                res.waypoint_events += [(t, kind, i) for kind, i in reference.update_vehicle_progress(state[:3])]
            vehicle.set_inputs(tau)
            state = vehicle.step(dt)
            ref = reference.step(dt)
            if progress is not None and k % 100 == 0:
                progress(k, steps)
    finally:
        if hasattr(vehicle, "close"):
            vehicle.close()
    wall = time.perf_counter() - wall0
    res.summary = summarize(res, controller, plant, "in-process", rate_hz, wall)
    if tracks_waypoints:
        res.summary.update(
            mission_items_total=len(reference.waypoints),
            mission_items_reached=len(reference.progress.reached),
            mission_complete=len(reference.progress.reached) == len(reference.waypoints),
        )
    return res


def position_errors(res: SimResult) -> list[float]:
    return [sqrt((s[0] - r[0]) ** 2 + (s[1] - r[1]) ** 2 + (s[2] - r[2]) ** 2) for s, r in zip(res.states, res.refs)]


def settle_time(t: list[float], err: list[float], bound: float) -> float | None:
    """Time after which ``err`` stays below ``bound``; ``None`` if it is above at the end."""
    last = None
    for i in range(len(err) - 1, -1, -1):
        if err[i] >= bound:
            last = i
            break
    if last is None:
        return t[0] if t else None
    return t[last + 1] if last + 1 < len(t) else None


def summarize(res: SimResult, controller: str, plant: str, loop: str, rate_hz: float, wall: float) -> dict[str, Any]:
    err = position_errors(res)
    sc = res.scenario
    duration = len(res.t) / rate_hz
    last_s, last_r = res.states[-1], res.refs[-1]
    flat = [v for row in res.ratios for v in row]
    return {
        "scenario": sc.name,
        "controller": controller,
        "plant": plant,
        "loop": loop,
        "duration_s": duration,
        "control_rate_hz": rate_hz,
        "steps": len(res.t),
        "wall_time_s": wall,
        "realtime_factor": duration / wall if wall > 0 else None,
        "settle_time_1m_s": settle_time(res.t, err, 1.0),
        "settle_time_0p1m_s": settle_time(res.t, err, 0.1),
        "final_position_error_m": err[-1],
        "final_heading_error_rad": wrap_angle(last_s[4] - last_r[4]),
        "final_pitch_error_rad": last_s[3] - last_r[3],
        "peak_tau_u_N": max(abs(t[0]) for t in res.taus),
        "peak_tau_q_Nm": max(abs(t[1]) for t in res.taus),
        "peak_tau_r_Nm": max(abs(t[2]) for t in res.taus),
        "estimate_ratio_min": min(flat) if flat else None,
        "estimate_ratio_max": max(flat) if flat else None,
        "max_position_error_m": max(err),
        "max_pitch_rad": max(abs(s[3]) for s in res.states),
    }


CSV_COLUMNS = ["t", *STATE_NAMES, *(f"{n}_d" for n in STATE_NAMES), "tau_u", "tau_q", "tau_r"]


def write_timeseries_csv(res: SimResult, path) -> None:
    """One row per control step; ``repr`` floats so a rerun can be compared byte for byte."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(CSV_COLUMNS) + "\n")
        for t, s, r, tau in zip(res.t, res.states, res.refs, res.taus):
            fh.write(",".join(repr(float(v)) for v in (t, *s, *r, *tau)) + "\n")
