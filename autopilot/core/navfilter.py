"""A navigation pre-filter for the controller: the measured state smoothed with the vehicle model.

Why: the backstepping law differentiates the position error twice on its way to the torques
(through the virtual controls and their derivatives) and multiplies the velocity errors by
``m_hat rho``; white noise of a few millimetres in position or millimetres per second in velocity
then makes the commanded moments change by tens of N m from one tick to the next (measured with
``--nav-noise default``: 20x the noise-free run). An observer that predicts the state from the
model and the torques it applied, and corrects the prediction towards the measurement at a
bandwidth well below the control rate, keeps what the navigation knows (bias, slow errors) and
drops what it does not (tick-to-tick jitter).

Per tick (forward Euler at the control period ``dt``):

* predict: velocities ``nu = (u, v, w, q, r)`` with the nominal model's accelerations (spec A) and
  the torques applied over the last tick; position with the kinematics ``R nu_hat + beta``;
  attitude with ``q_hat`` and ``r_hat / cos(theta)``;
* correct towards this tick's measurement: ``nu += dt L_v (nu_meas - nu)``;
  ``p += 2 dt w_p (p_meas - p)``, ``beta += dt w_p^2 (p_meas - p)`` (a second-order
  complementary filter: ``beta`` absorbs what the kinematics from the water-relative velocity
  miss, the current, so the filtered position has no steady lag in a current);
  ``theta += dt w_a (theta_meas - theta)``, ``psi`` likewise with the wrapped innovation.

With exact model and torques the estimation errors decay as ``exp(-L_v t)`` whatever the
controller does; model errors leave a velocity bias of order ``(f - f_nominal) / L_v``.

Latency (:func:`extrapolate`): a navigation solution is some milliseconds old when the controller
gets it (the default model: 10 ms, 50 ms for depth); at the paper's 6-10 m/s that is 6-10 cm of
along-track error no filter can see, the largest part of the tracking error under noise. An INS
time-stamps its output, so the latency is known: the state handed to the controller is the
estimate moved forward by it along the same model (positions with ``R nu + beta``, velocities with
the model's accelerations under the applied torques).
The equations are compiled once (``autopilot/core/law/step.py``: ``nav_filter_update``,
``extrapolate``), which the controller's tick calls; this module is their Python face.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .dynamics import params_row
from .law import step as law
from .params import VehicleParams


class NavFilter:
    """Observer of the 10-state from the navigation solution (see the module docstring), at the
    controller's bandwidths: ``L_v = bandwidth`` [1/s], ``w_p = bandwidth / 2`` [rad/s],
    ``w_a = bandwidth`` [1/s] (``gains.nav_filter_bw``)."""

    def __init__(self, params: VehicleParams, bandwidth: float = 2.0):
        self.params = params
        self.bandwidth = float(bandwidth)
        self._p = params_row(params)
        self._mem = np.zeros(law.N_MEM)
        self.state: tuple[float, ...] | None = None

    @property
    def beta(self) -> tuple[float, float, float]:
        """NED velocity the kinematics miss (current, velocity bias) [m/s]."""
        return tuple(self._mem[law.MEM_BETA:law.MEM_BETA + 3].tolist())  # type: ignore[return-value]

    def update(self, measured: Sequence[float], tau: Sequence[float], dt: float) -> tuple[float, ...]:
        """The filtered state after the measurement ``measured``; ``tau`` applied over the last tick."""
        self._mem[law.MEM_APPLIED:law.MEM_APPLIED + 3] = tau
        out = np.empty(10)
        law.nav_filter_update(np.array(measured, dtype=np.float64), dt, self._p, self.bandwidth, self._mem, out)
        self.state = tuple(out.tolist())
        return self.state


def extrapolate(state: Sequence[float], tau: Sequence[float], params: VehicleParams, latency_s: float,
                beta: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[float, ...]:
    """``state`` moved forward by ``latency_s`` [s] along the nominal model: one Euler step, exact to
    ``O(latency^2)``; ``beta`` [m/s] is the NED velocity the kinematics miss (the filter's current)."""
    mem = np.zeros(law.N_MEM)
    mem[law.MEM_APPLIED:law.MEM_APPLIED + 3] = tau
    mem[law.MEM_BETA:law.MEM_BETA + 3] = beta
    s = np.array(state, dtype=np.float64)
    law.extrapolate(s, latency_s, params_row(params), mem, True, np.empty(10))
    return tuple(s.tolist())


__all__ = ["NavFilter", "extrapolate"]
