"""What the scalar harness (:mod:`autopilot.sim.harness`) and the batched simulator
(:mod:`autopilot.sim.batch`) share, in a module that imports neither: the harness flies covered
runs through the batch and the batch finishes its pending steps the harness's way, so keeping these
here is what keeps the import graph acyclic (tests/test_architecture.py)."""

from __future__ import annotations

from autopilot.core.allocation import ActuatorLayout, achieved_tau, allocate

#: RK4 step of the reference generator [s]. The reference is a smooth trajectory with time constants
#: of seconds and its derivative is exact at every sample whatever the step, so one RK4 step per
#: 100 Hz control period moves it by < 1e-9 m from the 400 Hz integration of spec F (measured in
#: tests/test_core_scenarios.py) at a quarter of the cost.
REFERENCE_MAX_STEP_S = 0.01

#: Fraction of a run, at its end, over which ``steady_error_m`` is averaged.
STEADY_FRACTION = 0.2


def through_actuators(layout: ActuatorLayout, tau, u_nav: float, u_true: float, allocation=None):
    """``((tau_u, tau_q, tau_r) produced, saturated)``: the daemon's allocation of the demand (at the
    surge speed it is told, ``u_nav``) and the forces those commands make at the true speed, as the
    SIL bridge applies them. ``allocation``: that allocation if the controller already made it."""
    res = allocation if allocation is not None else allocate(layout, tau, u_nav)
    return achieved_tau(layout, res.thrust, res.fin_angle, u=u_true), res.saturated
