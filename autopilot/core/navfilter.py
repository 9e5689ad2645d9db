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
Pure: plain floats, deterministic.
"""

from __future__ import annotations

from math import cos, sin
from typing import Sequence

from .dynamics import derivatives
from .params import VehicleParams
from .virtual_controls import wrap_angle


class NavFilter:
    """Observer of the 10-state from the navigation solution (see the module docstring).

    ``velocity_bandwidth`` ``L_v`` [1/s], ``position_bandwidth`` ``w_p`` [rad/s] and
    ``attitude_bandwidth`` ``w_a`` [1/s]; ``dt`` is the control period [s].
    """

    def __init__(self, params: VehicleParams, velocity_bandwidth: float = 2.0, position_bandwidth: float = 1.0,
                 attitude_bandwidth: float = 2.0):
        self.params = params
        self.lv, self.wp, self.wa = float(velocity_bandwidth), float(position_bandwidth), float(attitude_bandwidth)
        self.state: tuple[float, ...] | None = None
        self.beta = [0.0, 0.0, 0.0]  #: NED velocity the kinematics miss (current, velocity bias) [m/s]

    def update(self, measured: Sequence[float], tau: Sequence[float], dt: float) -> tuple[float, ...]:
        """The filtered state after the measurement ``measured``; ``tau`` applied over the last tick."""
        if self.state is None or dt <= 0.0:
            self.state = tuple(measured)
            return self.state
        # predict over the last tick (model, applied torques, kinematics), then correct towards the
        # measurement of this tick: correcting the old estimate instead would lead it by one tick.
        x, y, z, th, ps, u, v, w, q, r = self.state
        d = derivatives(self.state, tau[0], tau[1], tau[2], self.params)
        cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
        kin = (cps * cth * u - sps * v + sth * cps * w, sps * cth * u + cps * v + sth * sps * w, -sth * u + cth * w)
        m = measured
        lv, wp, wa = self.lv * dt, self.wp * dt, self.wa * dt
        vel = [a + dt * da for a, da in zip((u, v, w, q, r), d[5:])]
        vel = [a + lv * (mm - a) for a, mm in zip(vel, m[5:])]
        pos = []
        for i, (p, k) in enumerate(zip((x, y, z), kin)):
            pred = p + dt * (k + self.beta[i])
            innov = m[i] - pred
            pos.append(pred + 2.0 * wp * innov)
            self.beta[i] += wp * self.wp * innov
        th_pred = th + dt * q
        ps_pred = ps + dt * r / cth
        th_new = th_pred + wa * (m[3] - th_pred)
        ps_new = ps_pred + wa * wrap_angle(m[4] - ps_pred)
        self.state = (*pos, th_new, ps_new, *vel)
        return self.state


def extrapolate(state: Sequence[float], tau: Sequence[float], params: VehicleParams, latency_s: float,
                beta: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[float, ...]:
    """``state`` moved forward by ``latency_s`` [s] along the nominal model: one Euler step, exact to ``O(latency^2)`` (a few 1e-5 m at 10 ms and 10 m/s, turning);
    ``beta`` [m/s] is the NED velocity the kinematics miss (the filter's current estimate)."""
    x, y, z, th, ps, u, v, w, q, r = state
    d = derivatives(state, tau[0], tau[1], tau[2], params, beta)
    lat = latency_s
    return (x + lat * d[0], y + lat * d[1], z + lat * d[2], th + lat * d[3], ps + lat * d[4],
            u + lat * d[5], v + lat * d[6], w + lat * d[7], q + lat * d[8], r + lat * d[9])


__all__ = ["NavFilter", "extrapolate"]
