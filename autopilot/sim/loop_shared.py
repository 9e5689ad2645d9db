"""What the scalar harness (:mod:`autopilot.sim.harness`) and the batched simulator
(:mod:`autopilot.sim.batch`) share, in a module that imports neither: the harness flies covered
runs through the batch and the batch finishes its pending steps the harness's way, so keeping these
here is what keeps the import graph acyclic (tests/test_architecture.py)."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.allocation import ActuatorLayout, achieved_tau, allocate
from autopilot.core.law import allocation as law_allocation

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
    SIL bridge applies them. ``allocation``: that allocation if the controller already made it.

    A fin-less layout's closed-form allocation is one compiled call: its commands are inside their
    limits and act alike at any speed, so what they produce is the allocation's own wrench (the same
    compiled sum as the commands' wrench, so the same floats), without building the result."""
    lin = layout._linear
    if allocation is None and lin is not None and math.isfinite(tau[0] + tau[1] + tau[2]):
        achieved = np.empty(3)
        how, saturated = law_allocation.achieved_of(float(tau[0]), float(tau[1]), float(tau[2]), *lin.arrays,
                                                    achieved)
        if how != law_allocation.SOLVER:
            return tuple(achieved.tolist()), bool(saturated)
    res = allocation if allocation is not None else allocate(layout, tau, u_nav)
    return achieved_tau(layout, res.thrust, res.fin_angle, u=u_true), res.saturated
