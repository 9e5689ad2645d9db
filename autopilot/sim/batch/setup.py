"""One run of a batch, set up from ``run_scenario``'s own arguments by ``run_scenario``'s own code.

:func:`prepare` builds the scenario, the controller, the reference and the plant exactly as
:func:`autopilot.sim.harness.run_scenario` does (the same constructors validate the same inputs),
then reads off the numbers the compiled loop needs. A run it does not cover gets a reason instead
(:data:`UNCOVERED` lists them), and is flown by the scalar harness.
"""

from __future__ import annotations

import functools
import math
from math import expm1
from dataclasses import dataclass, fields
from typing import Any

from autopilot.core.allocation import ActuatorLayout, default_layout
from autopilot.core.controller import AdaptiveController, ControllerGains
from autopilot.core.controller_kinds import make_controller
from autopilot.core.dynamics import PythonPlant, substeps
from autopilot.core.reference import CommandedReferenceTorques, PaperReferenceTorques, VirtualVehicle
from autopilot.sim.scenarios import Scenario, get_scenario, with_overrides

#: What the batched simulator does not fly (those runs go through the scalar harness).
UNCOVERED = (
    "plant other than 'python' (the FMU)", "derivative_mode 'central'",
    "waypoint guidance (missions) and depth schedules", "actuator layouts with fins",
    "a plant with fins, a thrust limit or net buoyancy (plant_actuators)",
    "a controller gain the batch does not know, set to other than its default",
)

#: The ControllerGains fields the batch flies (all of today's); a gain added later must be added
#: here once the batch's loop handles it, and until then sends a run that sets it to the harness.
KNOWN_GAINS = frozenset(("d0", "d1", "d2", "c1", "c2", "rho_u", "rho_q", "rho_r", "gamma_a", "box_lo", "box_hi",
                         "fd_step_s", "current_gain", "current_gain_filtered", "current_max_mps", "adapt_deadzone",
                         "adapt_leakage", "feedback_share", "nav_filter_bw", "nav_latency_s", "steering_share",
                         "actuator_lag_s"))

#: ``run_scenario``'s parameters, with its defaults.
DEFAULTS: dict[str, Any] = dict(
    controller="saturated", plant="python", rate_hz=100.0, duration=None, estimate_factor=None, gains=None,
    record_estimates=True, progress=None, derivative_mode="fast", current=None, actuator_limits=False,
    layout=None, nav_errors=None, current_compensation=False, actuator_aware=None, thrusters=None,
    initial_estimates=None, simulator="auto", converged_below_m=0.1, plant_actuators=None, vehicle=None,
)


@dataclass
class RunSetup:
    """A covered run: the objects ``run_scenario`` would have made, and its step count."""

    scenario: Scenario
    rate_hz: float
    dt: float
    steps: int
    controller: AdaptiveController
    reference: VirtualVehicle
    plant: PythonPlant
    layout: ActuatorLayout
    actuator_limits: bool
    actuator_aware: bool
    nav_errors: Any
    kind: str  #: controller kind, for the summary
    record_estimates: bool = True
    converged_below_m: float = 0.1  #: the bound of ``settle_time_converged_s`` [m]


def prepare(scenario: Scenario | str, **kwargs: Any) -> RunSetup | str:
    """The run's setup, or why the compiled loop does not cover it; raises what ``run_scenario`` would raise."""
    unknown = set(kwargs) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"prepare: unexpected arguments {sorted(unknown)}")
    a = {**DEFAULTS, **kwargs}
    reason = _argument_reason(a)
    if reason:
        return reason
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    sc = with_overrides(sc, a["duration"], a["estimate_factor"], a["current"])
    if not (a["rate_hz"] > 0):
        return "rate must be > 0 (the harness raises)"
    dt = 1.0 / a["rate_hz"]
    steps = int(round(sc.duration_s * a["rate_hz"]))
    limits = bool(a["actuator_limits"])
    aware = limits if a["actuator_aware"] is None else bool(a["actuator_aware"])
    layout = a["layout"] or _default_layout()
    ctrl = make_controller(a["controller"], sc.nominal, a["gains"], sc.estimate_factor,
                           derivative_mode=a["derivative_mode"], current_compensation=a["current_compensation"],
                           initial_estimates=a["initial_estimates"], actuators=layout if aware else None)
    reference = sc.make_reference(max_step=_reference_max_step())
    reason = _world_reason(sc, ctrl, reference, layout, limits or aware, a["nav_errors"], dt, steps)
    if reason:
        return reason
    td = a["thrusters"]
    if td is not None and not td.is_off:
        plant = PythonPlant(sc.plant, sc.vehicle_initial_state, 0.0025, td.time_constant_s, td.rate_limit)
    else:
        plant = PythonPlant(sc.plant, sc.vehicle_initial_state, 0.0025)
    return RunSetup(sc, float(a["rate_hz"]), dt, steps, ctrl, reference, plant, layout, limits, aware,
                    a["nav_errors"], a["controller"], bool(a["record_estimates"]), float(a["converged_below_m"]))


@functools.cache
def _default_layout() -> ActuatorLayout:
    """One default layout for every run of this process that names none: it is immutable, and
    making one (its allocation's fast path and decoupling) costs about half of a run's setup."""
    return default_layout()


def _reference_max_step() -> float:
    from autopilot.sim.loop_shared import REFERENCE_MAX_STEP_S

    return REFERENCE_MAX_STEP_S


def _argument_reason(a: dict[str, Any]) -> str:
    if a["simulator"] != "auto":
        return f"simulator {a['simulator']!r} asked for"
    if a["plant"] != "python":
        return "plant other than 'python'"
    if a["derivative_mode"] != "fast":
        return "derivative_mode 'central'"
    if a["vehicle"] is not None:
        return "a vehicle file (run_scenario resolves it first)"
    if a["plant_actuators"] is not None and not a["plant_actuators"].is_ideal:
        return "a plant with fins, a thrust limit or net buoyancy"
    return _gains_reason(a["gains"])


def _gains_reason(gains: ControllerGains | None) -> str:
    """A gain the batch does not know yet (not in :data:`KNOWN_GAINS`), set away from its default."""
    g = gains or ControllerGains()
    default = ControllerGains()
    for f in fields(g):
        if f.name not in KNOWN_GAINS and getattr(g, f.name) != getattr(default, f.name):
            return f"controller gain {f.name} (not known to the batch)"
    return ""


def _world_reason(sc: Scenario, ctrl: AdaptiveController, reference, layout: ActuatorLayout, allocates: bool,
                  nav_errors, dt: float, steps: int) -> str:
    if steps < 1:
        return "a run of no step"
    if not isinstance(reference, VirtualVehicle):
        return "waypoint guidance"
    law = reference.torques
    if isinstance(law, CommandedReferenceTorques) and law.depth_schedule:
        return "depth schedule"
    if not isinstance(law, (PaperReferenceTorques, CommandedReferenceTorques)):
        return "reference torque law"
    if allocates and layout._linear is None:
        return "actuator layout with fins"
    return ""


def reference_row(reference: VirtualVehicle) -> list[float]:
    """The reference columns of the compiled law (``autopilot.core.law.plant`` REF_*)."""
    return reference.torques.row()


def gains_row(ctrl: AdaptiveController) -> list[float]:
    """The gains row of the compiled law (``autopilot.core.law.torque`` G_* columns)."""
    return ctrl.gains_row.tolist()


def world_row(s: RunSetup) -> list[float]:
    """The world columns of the compiled loop (``autopilot.core.law.plant`` W_*)."""
    cur = s.scenario.current
    cn, ce, cd = cur.ned(0.0)
    var = cur.variation
    varied = [0.0] * 6 if var is None else [1.0, cur.speed_mps, cur.direction_deg, var.period_s,
                                            var.speed_amplitude_mps, var.direction_amplitude_deg]
    n = substeps(s.dt, s.plant.max_step)
    p = s.plant
    T = p.thruster_time_constant
    thrust = [1.0, -expm1(-(s.dt / n) / T) if T > 0.0 else 1.0, *p.thruster_rate_limit] if p.has_thruster_dynamics \
        else [0.0] * 5
    return [cn, ce, cd, s.dt, float(n), float(substeps(s.dt, s.reference.max_step)),
            float(s.actuator_limits), float(s.actuator_aware), float(s.nav_errors is not None), *varied, *thrust,
            s.converged_below_m]
