"""Reference generator: the virtual vehicle of eq. (4) driven by reference torques (spec B, F, F.2).

The virtual vehicle is the 5-DOF model on the *nominal* parameters. Its torques are a known
function ``tau_d(t, sd)``, so the reference derivatives the controller needs are exact: they are the
model's right-hand side at the sample. Torque laws are small callables:

* :class:`PaperReferenceTorques`: eq. (37) (cruise 5 m/s, straight until 150 s, then a gentle curve);
* :class:`CommandedReferenceTorques`: model-cancelling law of F.2 that drives ``ud -> U``,
  ``thd -> theta_c`` and ``rd -> r_c``; the commands may be changed between steps (guidance).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import cos, sin, tanh
from typing import Callable, Sequence

from .controller import ReferenceSample
from .dynamics import State, derivatives, rk4_step, substeps
from .params import ConfigError, VehicleParams, state_from_sequence

#: ``law(t, sd, params, t_step)``: ``t`` [s] for the continuous terms, ``t_step`` the start of the
#: integration step, which selects discrete branches (schedule switches), so that a switch at a
#: step boundary is integrated exactly whatever the step size.
TorqueLaw = Callable[[float, Sequence[float], VehicleParams, float], tuple[float, float, float]]


@dataclass
class PaperReferenceTorques:
    """Eq. (37) read as in spec F (A19-A21).

    ``curve_sign`` selects the reading of the post-switch term: ``-1`` gives
    ``5 sin(0.0061 t) - 5 cos(0.0061 t)`` (default), ``+1`` the alternative ``+``.
    """

    switch_time_s: float = 150.0
    cruise_speed_mps: float = 5.0
    curve_sign: float = -1.0

    def __call__(self, t: float, sd: Sequence[float], p: VehicleParams, t_step: float | None = None):
        _, _, _, thd, _, ud, vd, wd, qd, rd = sd
        tau_u = self.cruise_speed_mps * p.d11 - (p.m22 * vd * rd - p.m33 * wd * qd)
        tau_q = -(p.m33 - p.m11) * ud * wd + p.d55 * qd + p.G * sin(thd) - p.m55 * (thd + 0.2 * qd)
        tau_r = -(p.m11 - p.m22) * ud * vd
        if (t if t_step is None else t_step) >= self.switch_time_s:
            tau_r += 5.0 * sin(0.0061 * t) + self.curve_sign * 5.0 * cos(0.0061 * t)
        return tau_u, tau_q, tau_r


@dataclass
class CommandedReferenceTorques:
    """Model-cancelling reference torques of spec F.2.

    Commands: ``speed_mps`` (U), ``pitch_rad`` (theta_c, ignored while ``depth_schedule`` is set),
    ``yaw_rate_radps`` (r_c). ``depth_schedule`` is a list of ``(t_start_s, z_cmd_m)``; while set,
    ``theta_c = -theta_max tanh(k_z (z_cmd - zd))``.
    """

    speed_mps: float = 2.0
    pitch_rad: float = 0.0
    yaw_rate_radps: float = 0.0
    depth_schedule: tuple[tuple[float, float], ...] | None = None
    k_u: float = 0.2  #: speed loop rate [1/s]
    wn: float = 0.5  #: pitch loop natural frequency [rad/s]
    zeta: float = 1.0  #: pitch loop damping ratio
    k_r: float = 0.3  #: yaw-rate loop rate [1/s]
    theta_max: float = 0.35  #: depth law pitch limit [rad]
    k_z: float = 0.05  #: depth law gain [1/m]

    def pitch_command(self, t: float, zd: float) -> float:
        """theta_c [rad] at schedule time ``t`` [s] and reference depth ``zd`` [m]."""
        if not self.depth_schedule:
            return self.pitch_rad
        z_cmd = self.depth_schedule[0][1]
        for t_start, z in self.depth_schedule:
            if t >= t_start:
                z_cmd = z
        return -self.theta_max * tanh(self.k_z * (z_cmd - zd))

    def __call__(self, t: float, sd: Sequence[float], p: VehicleParams, t_step: float | None = None):
        _, _, zd, thd, _, ud, vd, wd, qd, rd = sd
        theta_c = self.pitch_command(t if t_step is None else t_step, zd)
        tau_u = -p.m22 * vd * rd + p.m33 * wd * qd + p.d11 * ud + p.m11 * self.k_u * (self.speed_mps - ud)
        tau_q = (
            -(p.m33 - p.m11) * ud * wd + p.d55 * qd + p.G * sin(thd)
            + p.m55 * (-self.wn * self.wn * (thd - theta_c) - 2.0 * self.zeta * self.wn * qd)
        )
        tau_r = -(p.m11 - p.m22) * ud * vd + p.d66 * rd + p.m66 * self.k_r * (self.yaw_rate_radps - rd)
        return tau_u, tau_q, tau_r


class VirtualVehicle:
    """The reference trajectory: nominal model + reference torques, RK4 with sub-steps of ``max_step`` [s]."""

    def __init__(self, nominal: VehicleParams, sd0: Sequence[float], torques: TorqueLaw, max_step: float = 0.0025):
        self.params = nominal
        self.torques = torques
        self.sd: State = state_from_sequence(sd0, "reference initial state")
        self.time = 0.0
        if not max_step > 0:
            raise ConfigError(f"max_step: must be > 0 s, got {max_step!r}")
        self.max_step = max_step

    def rate(self, t: float, sd: Sequence[float], t_step: float | None = None) -> State:
        """Exact ``sd'`` at ``(t, sd)`` (discrete branches chosen at ``t_step``, default ``t``)."""
        return derivatives(sd, *self.torques(t, sd, self.params, t if t_step is None else t_step), self.params)

    def sample(self) -> ReferenceSample:
        """Reference state and its derivative at the current time."""
        return ReferenceSample(self.sd, self.rate(self.time, self.sd))

    def step(self, dt: float) -> ReferenceSample:
        """Advance by ``dt`` [s] and return the new sample (the interface guidance also has)."""
        self.advance(dt)
        return self.sample()

    def advance(self, dt: float) -> None:
        n = substeps(dt, self.max_step)
        h = dt / n
        s = self.sd
        for i in range(n):
            t0 = self.time + i * h
            s = rk4_step(lambda t, x: self.rate(t, x, t0), t0, s, h)
        self.sd = s
        self.time += dt
