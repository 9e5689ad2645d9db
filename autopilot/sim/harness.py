"""In-process closed-loop simulation: controller at the control rate (zero-order hold), plant by RK4.

``run_scenario`` is what ``auv-sim run --loop in-process`` and the benchmarks call. The plant is the
Python model (``plant="python"``) or the compiled FMU stepped through fmpy (``plant="fmu"``, a
standard co-simulation loop: set inputs, doStep, get outputs).

The world of a run, as in software in the loop: the scenario's ocean current (or ``current``) is
the plant's current input; with ``actuator_limits`` (``auv-sim run``'s default; off in this API so
existing callers fly the paper's unlimited vehicle unless they ask) the controller's demand goes
through the daemon's allocation and actuator limits (:func:`autopilot.core.allocation.allocate`,
the daemon's default layout unless ``layout``) and the plant gets the forces those commands
produce, exactly as the SIL bridge applies the commands it receives; with ``nav_errors`` the
controller (and the waypoint guidance) sees the navigation solution, not the true state. Every
tracking figure of the summary is computed from the true state.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from math import sqrt
from typing import Any

from autopilot.core.allocation import ActuatorLayout, default_layout
from autopilot.core.controller import AdaptiveController, ControllerGains
from autopilot.core.controller_kinds import make_controller
from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import STATE_NAMES, ConfigError
from autopilot.core.virtual_controls import wrap_angle

from .loop_shared import REFERENCE_MAX_STEP_S, STEADY_FRACTION, through_actuators
from .ocean import Current
from .scenarios import Scenario, get_scenario, on_vehicle, with_overrides
from .vehicle_runs import fin_summary, fly_finned_plant, load, vehicle_arguments

PLANTS = ("python", "fmu")
#: ``run_scenario(simulator=...)``: the compiled loop where it covers the run, or always the Python loop.
SIMULATORS = ("auto", "scalar")


@dataclass
class SimResult:
    """Time series (one entry per control step) and the summary of one run."""

    scenario: Scenario
    t: list[float] = field(default_factory=list)
    states: list[tuple[float, ...]] = field(default_factory=list)
    refs: list[tuple[float, ...]] = field(default_factory=list)
    taus: list[tuple[float, float, float]] = field(default_factory=list)
    ratios: list[list[float]] = field(default_factory=list)  #: 22 estimate ratios per step
    #: what the controller was given per step (only with navigation errors)
    navs: list[tuple[float, ...]] = field(default_factory=list)
    #: (tau_u, tau_q, tau_r) the actuators produced per step (= taus with actuator limits off)
    applied: list[tuple[float, float, float]] = field(default_factory=list)
    #: a waypoint run's planned path (north, east, depth, acceptance radius) [m], from the start
    plan: list[tuple[float, float, float, float]] = field(default_factory=list)
    saturated_steps: int = 0  #: steps at which the allocation could not reproduce the demand
    #: the controller's current estimate (NED, m/s) per step (only with current compensation)
    current_estimates: list[tuple[float, float, float]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    waypoint_events: list[tuple[float, str, int]] = field(default_factory=list)
    #: the plant's fin deflections [rad] per step (a vehicle with fins in its plant)
    fin_angles: list[tuple[float, ...]] = field(default_factory=list)


def make_plant(kind: str, scenario: Scenario, max_step: float = 0.0025, fmi_version: int = 2, thrusters=None,
               actuators=None):
    """The plant; ``thrusters`` (a :class:`plant_fmu.plant.ThrusterDynamics`): the thrusters' lag and rate
    limit; ``actuators`` (:class:`~autopilot.core.plant_actuators.PlantActuators`): fins, thrust limit, buoyancy."""
    if kind == "python":
        if thrusters is not None and not thrusters.is_off:
            return PythonPlant(scenario.plant, scenario.vehicle_initial_state, max_step,
                               thrusters.time_constant_s, thrusters.rate_limit, actuators=actuators)
        return PythonPlant(scenario.plant, scenario.vehicle_initial_state, max_step, actuators=actuators)
    if kind == "fmu":
        from plant_fmu.plant import FmuPlant

        return FmuPlant(scenario.plant, scenario.vehicle_initial_state, max_step=max_step, fmi_version=fmi_version,
                        thrusters=thrusters, actuators=actuators)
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
    current: Current | None = None,
    actuator_limits: bool = False,
    layout: ActuatorLayout | None = None,
    nav_errors=None,
    current_compensation: bool = False,
    actuator_aware: bool | None = None,
    thrusters=None,
    initial_estimates=None,
    simulator: str = "auto",
    converged_below_m: float = 0.1,
    vehicle=None,
    plant_actuators=None,
) -> SimResult:
    """Fly ``scenario`` in closed loop and return the time series and ``summary`` (SI units).

    ``current`` overrides the scenario's; ``nav_errors`` is a
    :class:`autopilot.sim.navigation_errors.NavigationErrors` (or ``None``: perfect navigation);
    ``thrusters`` a :class:`plant_fmu.plant.ThrusterDynamics` (FMU plant only); ``initial_estimates``
    the controller's starting estimates per channel (default ``estimate_factor`` x nominal);
    ``converged_below_m`` [m] the bound of the summary's ``settle_time_converged_s``; ``vehicle`` a
    vehicle file's name or path or a :class:`autopilot.vehicle_files.Vehicle`: its nominal model,
    true plant and plant actuators, layout, gains and guidance fly the scenario (:func:`on_vehicle`)
    where the arguments do not say otherwise; ``plant_actuators`` a
    :class:`~autopilot.core.plant_actuators.PlantActuators` (fins, thrust limit, buoyancy: the
    scalar loop flies those).
    ``simulator``: ``"auto"`` flies the run with the compiled loop of :mod:`autopilot.sim.batch`
    when it covers the options (the same time series and summary, bit for bit, several times
    faster), else with the loop below; ``"scalar"`` always with the loop below."""
    if simulator not in SIMULATORS:
        raise ConfigError(f"simulator: expected one of {', '.join(SIMULATORS)}, got {simulator!r}")
    if vehicle is not None:
        vehicle = load(vehicle)
        scenario = on_vehicle(get_scenario(scenario) if isinstance(scenario, str) else scenario, vehicle)
        args = vehicle_arguments(vehicle, actuator_limits)
        layout, gains = layout or args["layout"], gains or args["gains"]
        thrusters = thrusters if thrusters is not None else args["thrusters"]
        actuator_aware = args["actuator_aware"] if actuator_aware is None else actuator_aware
        plant_actuators = plant_actuators if plant_actuators is not None else args["plant_actuators"]
    if simulator == "auto":
        batched = run_batched(dict(
            scenario=scenario, controller=controller, plant=plant, rate_hz=rate_hz, duration=duration,
            estimate_factor=estimate_factor, gains=gains, record_estimates=record_estimates, progress=progress,
            derivative_mode=derivative_mode, current=current, actuator_limits=actuator_limits, layout=layout,
            nav_errors=nav_errors, current_compensation=current_compensation, actuator_aware=actuator_aware,
            thrusters=thrusters, initial_estimates=initial_estimates, converged_below_m=converged_below_m,
            plant_actuators=plant_actuators))
        if batched is not None:
            return batched
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    sc = with_overrides(sc, duration, estimate_factor, current)
    if not (rate_hz > 0):
        raise ConfigError(f"rate: must be > 0 Hz, got {rate_hz!r}")
    dt = 1.0 / rate_hz
    steps = int(round(sc.duration_s * rate_hz))
    # current_compensation / actuator_aware: the controller options of issue 11 (docs/controller-current.md);
    # actuator_aware follows actuator_limits unless given: the daemon, which allocates, is aware by default.
    if actuator_aware is None:
        actuator_aware = actuator_limits
    layout = layout or default_layout()   # one object for the controller and the actuators (allocation_for)
    ctrl = make_controller(controller, sc.nominal, gains, sc.estimate_factor, derivative_mode=derivative_mode,
                           current_compensation=current_compensation, initial_estimates=initial_estimates,
                           actuators=layout if actuator_aware else None)
    reference = sc.make_reference(max_step=REFERENCE_MAX_STEP_S)
    vehicle = make_plant(plant, sc, thrusters=thrusters, actuators=plant_actuators)
    actuators = layout if actuator_limits else None
    fins = bool(getattr(vehicle, "fin_angles", ()))  # the plant's own fins take the fin commands
    if nav_errors is not None:
        nav_errors.reset(dt)
    res = SimResult(sc)
    ref = reference.sample()
    state = vehicle.state
    tracks_waypoints = hasattr(reference, "update_vehicle_progress")
    wall0 = time.perf_counter()
    try:
        for k in range(steps):
            t = k * dt
            nav = state if nav_errors is None else nav_errors.measure(state)
            out = ctrl.step(nav, ref, dt)
            tau = (out.tau_u, out.tau_q, out.tau_r)
            applied = tau
            if fins:
                applied, saturated = fly_finned_plant(vehicle, actuators, tau, nav, state, sc.current.ned(t),
                                                      ctrl.allocation_for(actuators, tau, nav[5]) if actuators else None)
                res.saturated_steps += saturated
                res.fin_angles.append(vehicle.fin_angles)
            elif actuators is not None:
                applied, saturated = through_actuators(actuators, tau, nav[5], state[5], ctrl.allocation_for(actuators, tau, nav[5]))
                res.saturated_steps += saturated
            res.t.append(t)
            res.states.append(state)
            res.refs.append(ref.sd)
            res.taus.append(tau)
            res.applied.append(applied)
            if nav_errors is not None:
                res.navs.append(nav)
            if record_estimates:
                res.ratios.append(ctrl.estimate_ratios())
            if current_compensation:
                res.current_estimates.append(ctrl.current_ned)
            if tracks_waypoints:
                res.waypoint_events += [(t, kind, i) for kind, i in reference.update_vehicle_progress(nav[:3])]
            if not fins:
                vehicle.set_inputs(applied, sc.current.ned(t))
            state = vehicle.step(dt)
            ref = reference.step(dt)
            if progress is not None and k % 100 == 0:
                progress(k, steps)
    finally:
        if hasattr(vehicle, "close"):
            vehicle.close()
    wall = time.perf_counter() - wall0
    finish_summary(res, controller, plant, rate_hz, wall, actuator_limits, nav_errors, thrusters, ctrl,
                   converged_below_m)
    res.summary["steps_in_python"] = len(res.t)  # this loop: every step
    if tracks_waypoints:
        from mission.deviation import plan_deviation

        res.plan = [(*res.states[0][:3], 0.0)] + [tuple(w[:4]) for w in reference.waypoints]
        # until the last waypoint is reached or missed: the loiter after it is no part of the plan
        last = [t for t, _, i in res.waypoint_events if i == len(reference.waypoints) - 1]
        flown = [x for t, x in zip(res.t, res.states) if not last or t <= last[0]]
        res.summary.update(plan_deviation([p[:3] for p in res.plan], flown))
        res.summary.update(
            mission_items_total=len(reference.waypoints),
            mission_items_reached=len(reference.progress.reached),
            mission_complete=len(reference.progress.reached) == len(reference.waypoints),
        )
    return res


def finish_summary(res: SimResult, controller: str, plant: str, rate_hz: float, wall: float, actuator_limits: bool,
                   nav_errors, thrusters, ctrl: AdaptiveController, converged_below_m: float = 0.1) -> None:
    """``res.summary`` of a flown run (both simulators)."""
    res.summary = summarize(res, controller, plant, "in-process", rate_hz, wall, converged_below_m)
    res.summary.update(world_summary(res.scenario.current, actuator_limits, nav_errors, res))
    res.summary["thruster_dynamics"] = None if thrusters is None else {
        "time_constant_s": thrusters.time_constant_s, "rate_limit": list(thrusters.rate_limit)}
    res.summary.update(controller_summary(ctrl, res))
    if res.fin_angles:
        res.summary.update(fin_summary(res.fin_angles, 1.0 / rate_hz))


def run_batched(arguments: dict[str, Any]) -> SimResult | None:
    """The run flown by the compiled loop (a batch of one, recorded), or None where it does not
    cover the options or cannot tell the controller's error (the scalar loop flies it then)."""
    from . import batch

    try:
        setup = batch.prepare(**arguments)
    except Exception:  # noqa: BLE001 - the scalar loop raises the same error, from the usual place
        return None
    if not isinstance(setup, batch.RunSetup):
        return None
    (out,), wall = batch.fly([setup], record_first=True, progress=arguments["progress"])
    if out.failed:
        if out.error is None:
            return None
        raise out.error
    res = SimResult(setup.scenario)
    batch.fill_result(res, setup, out)
    finish_summary(res, setup.kind, "python", setup.rate_hz, wall, setup.actuator_limits, setup.nav_errors,
                   arguments["thrusters"], setup.controller, setup.converged_below_m)
    res.summary["steps_in_python"] = out.summary["steps_in_python"]
    return res


def controller_summary(ctrl: AdaptiveController, res: SimResult) -> dict[str, Any]:
    """The controller options of the run and what they did (adaptation frozen, current estimate)."""
    out: dict[str, Any] = {"current_compensation": ctrl.current_compensation,
                           "actuator_aware": ctrl.actuators is not None,
                           "adaptation_frozen_steps": ctrl.frozen_steps}
    if ctrl.current_compensation:
        out["current_estimate_ned_mps"] = list(ctrl.current_ned)
        out["current_estimate_max_mps"] = max((sqrt(sum(c * c for c in v)) for v in res.current_estimates), default=0.0)
    return out


def world_summary(current: Current, actuator_limits: bool, nav_errors, res: SimResult) -> dict[str, Any]:
    n = len(res.t)
    return {
        "current": current.to_dict(),
        "actuator_limits": bool(actuator_limits),
        "actuator_saturated_fraction": res.saturated_steps / n if n else 0.0,
        "nav_noise": None if nav_errors is None else nav_errors.describe(),
        "nav_position_error_rms_m": nav_position_error_rms(res),
    }


def nav_position_error_rms(res: SimResult) -> float | None:
    """Rms distance [m] between the navigation and the true position over the last 20 % of the
    run (None without navigation errors): the part of ``steady_error_m`` no controller can see."""
    if not res.navs:
        return None
    start = min(len(res.navs) - 1, int(len(res.navs) * (1.0 - STEADY_FRACTION)))
    sq = [(n[0] - s[0]) ** 2 + (n[1] - s[1]) ** 2 + (n[2] - s[2]) ** 2
          for n, s in zip(res.navs[start:], res.states[start:])]
    return sqrt(sum(sq) / len(sq))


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


def summarize(res: SimResult, controller: str, plant: str, loop: str, rate_hz: float, wall: float,
              converged_below_m: float = 0.1) -> dict[str, Any]:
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
        "converged_below_m": converged_below_m,
        "settle_time_converged_s": settle_time(res.t, err, converged_below_m),
        "final_position_error_m": err[-1],
        "final_heading_error_rad": wrap_angle(last_s[4] - last_r[4]),
        "final_pitch_error_rad": last_s[3] - last_r[3],
        "peak_tau_u_N": max(abs(t[0]) for t in res.taus),
        "peak_tau_q_Nm": max(abs(t[1]) for t in res.taus),
        "peak_tau_r_Nm": max(abs(t[2]) for t in res.taus),
        **peak_applied(res),
        "estimate_ratio_min": min(flat) if flat else None,
        "estimate_ratio_max": max(flat) if flat else None,
        "max_position_error_m": max(err),
        "max_pitch_rad": max(abs(s[3]) for s in res.states),
        "steady_error_m": steady_error(err),
        "command_rms_change": command_rms_change(res.taus),
    }


def peak_applied(res: SimResult) -> dict[str, float | None]:
    """Peaks of what the actuators produced (``tau_*_applied``), beside the demand's ``peak_tau_*``."""
    names = ("peak_tau_u_applied_N", "peak_tau_q_applied_Nm", "peak_tau_r_applied_Nm")
    if not res.applied:
        return dict.fromkeys(names)
    return {n: max(abs(t[i]) for t in res.applied) for i, n in enumerate(names)}


def steady_error(err: list[float]) -> float:
    """Mean position error [m] over the last 20 % of the samples (at least one)."""
    tail = err[min(len(err) - 1, int(len(err) * (1.0 - STEADY_FRACTION))):]
    return sum(tail) / len(tail)


def command_rms_change(taus: list[tuple[float, float, float]]) -> dict[str, float]:
    """Per commanded axis, the rms of the tick-to-tick change of the controller's demand
    (``tau_u`` [N], ``tau_q`` and ``tau_r`` [N m]); 0 for a run of one tick."""
    out = {}
    for i, name in enumerate(("tau_u", "tau_q", "tau_r")):
        diffs = [b[i] - a[i] for a, b in zip(taus, taus[1:])]
        out[name] = sqrt(sum(d * d for d in diffs) / len(diffs)) if diffs else 0.0
    return out


#: ``tau_*`` is the controller's demand; ``tau_*_applied`` what the actuator commands produce (the
#: allocation within the actuators' limits; a modelled thruster lag acts after it, inside the plant).
CSV_COLUMNS = ["t", *STATE_NAMES, *(f"{n}_d" for n in STATE_NAMES), "tau_u", "tau_q", "tau_r",
               "tau_u_applied", "tau_q_applied", "tau_r_applied"]
#: Added after CSV_COLUMNS when the run had navigation errors: what the controller was given.
NAV_COLUMNS = [f"{n}_nav" for n in STATE_NAMES]


def write_timeseries_csv(res: SimResult, path) -> None:
    """One row per control step; ``repr`` floats so a rerun can be compared byte for byte."""
    navs = res.navs if res.navs else None
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(CSV_COLUMNS + (NAV_COLUMNS if navs else [])) + "\n")
        applied = res.applied if len(res.applied) == len(res.taus) else res.taus
        for i, (t, s, r, tau) in enumerate(zip(res.t, res.states, res.refs, res.taus)):
            extra = navs[i] if navs else ()
            fh.write(",".join(repr(float(v)) for v in (t, *s, *r, *tau, *applied[i], *extra)) + "\n")
