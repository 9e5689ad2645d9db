"""5-DOF AUV dynamics (spec section A, eq. 3 of the paper) and a fixed-step RK4 integrator.

State ``s = (x, y, z, theta, psi, u, v, w, q, r)`` in NED / body axes, roll ignored. ``u, v, w`` are
the body velocities *through the water*. With an ocean current (NED water velocity, m/s) the
kinematics add the current: ``eta1' = J1(eta2) nu1 + v_current``; the damping and Coriolis/Munk
terms see the relative velocity (the state). With zero current this is exactly the paper's model.
The current is treated as constant over a step (irrotational, slowly varying), the usual
assumption for this form.

Plain floats and ``math`` keep one evaluation around 2 us; the C model in ``plant_fmu/`` implements
the same equations term for term.
"""

from __future__ import annotations

from math import ceil, cos, expm1, isfinite, sin
from typing import Callable, Sequence

from .params import VehicleParams

State = tuple[float, ...]


def derivatives(
    s: Sequence[float],
    tau_u: float,
    tau_q: float,
    tau_r: float,
    p: VehicleParams,
    current_ned: Sequence[float] = (0.0, 0.0, 0.0),
) -> State:
    """Time derivative of the 10-state vector for body forces ``tau_u`` [N], ``tau_q``, ``tau_r`` [N m]."""
    _, _, _, th, ps, u, v, w, q, r = s
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    cn, ce, cd = current_ned
    return (
        cps * cth * u - sps * v + sth * cps * w + cn,
        sps * cth * u + cps * v + sth * sps * w + ce,
        -sth * u + cth * w + cd,
        q,
        r / cth,
        (p.m22 * v * r - p.m33 * w * q - p.d11 * u + tau_u) / p.m11,
        (-p.m11 * u * r - p.d22 * v) / p.m22,
        (p.m11 * u * q - p.d33 * w) / p.m33,
        ((p.m33 - p.m11) * u * w - p.d55 * q - p.G * sth + tau_q) / p.m55,
        ((p.m11 - p.m22) * u * v - p.d66 * r + tau_r) / p.m66,
    )


def rk4_step(f: Callable[[float, State], State], t: float, s: State, dt: float) -> State:
    """One classical Runge-Kutta step of ``s' = f(t, s)`` with step ``dt`` [s]."""
    h2 = 0.5 * dt
    k1 = f(t, s)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(s, k1)])
    k3 = f(t + h2, [a + h2 * b for a, b in zip(s, k2)])
    k4 = f(t + dt, [a + dt * b for a, b in zip(s, k3)])
    h6 = dt / 6.0
    return tuple([a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)])


class PythonPlant:
    """The simulated vehicle in pure Python: zero-order-hold inputs, RK4 sub-steps.

    ``step(dt)`` advances by one communication step ``dt`` [s] using ``ceil(dt / max_step)`` equal
    RK4 sub-steps (the FMU does the same, so the two agree to round-off).

    Thruster dynamics, as the plant FMU's parameters of the same names (``plant_fmu/model.c``): the
    forces that act (:attr:`forces`) follow the commanded ones through a first-order lag
    ``thruster_time_constant`` [s] and change by at most ``thruster_rate_limit`` = (surge [N/s],
    pitch [N m/s], yaw [N m/s]) per second, updated once per RK4 sub-step and held over it. 0 is
    none; all 0 (the default) and the commanded forces act at once, exactly the plant of before.
    """

    def __init__(self, params: VehicleParams, state0: Sequence[float], max_step: float = 0.0025,
                 thruster_time_constant: float = 0.0,
                 thruster_rate_limit: Sequence[float] = (0.0, 0.0, 0.0)):
        if not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 s, got {max_step!r}")
        rates = tuple(float(v) for v in thruster_rate_limit)
        if len(rates) != 3 or not all(isfinite(v) and v >= 0.0 for v in (thruster_time_constant, *rates)):
            raise ValueError("thruster dynamics: time constant and 3 rate limits must be finite and >= 0, "
                             f"got {thruster_time_constant!r}, {thruster_rate_limit!r}")
        self.params = params
        self.state: State = tuple(float(v) for v in state0)
        self.max_step = float(max_step)
        self.tau = (0.0, 0.0, 0.0)
        self.current_ned = (0.0, 0.0, 0.0)
        self.time = 0.0
        self.thruster_time_constant = float(thruster_time_constant)
        self.thruster_rate_limit = rates
        #: the forces the thrusters produce now [N, N m, N m]; they start at the (zero) command, as the FMU's
        self.forces = self.tau

    @property
    def has_thruster_dynamics(self) -> bool:
        return self.thruster_time_constant > 0.0 or any(self.thruster_rate_limit)

    def set_inputs(self, tau: Sequence[float], current_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.tau = tuple(float(v) for v in tau)
        self.current_ned = tuple(float(v) for v in current_ned)

    def step(self, dt: float) -> State:
        if self.has_thruster_dynamics:
            return self._step_with_thrusters(dt)
        n = substeps(dt, self.max_step)
        h = dt / n
        tu, tq, tr = self.tau
        p, c = self.params, self.current_ned

        def f(_t: float, s: State) -> State:
            return derivatives(s, tu, tq, tr, p, c)

        s = self.state
        for i in range(n):
            s = rk4_step(f, self.time + i * h, s, h)
        self.state = s
        self.forces = self.tau
        self.time += dt
        return s

    def _step_with_thrusters(self, dt: float) -> State:
        n = substeps(dt, self.max_step)
        h = dt / n
        T = self.thruster_time_constant
        # the exact response of the lag to a held command over one sub-step (the FMU's expm1 form)
        gain = -expm1(-h / T) if T > 0.0 else 1.0
        p, c, s = self.params, self.current_ned, self.state
        for i in range(n):
            f3 = thruster_update(self.forces, self.tau, self.thruster_rate_limit, gain, h)
            self.forces = f3

            def f(_t: float, x: State, f3=f3) -> State:
                return derivatives(x, f3[0], f3[1], f3[2], p, c)

            s = rk4_step(f, self.time + i * h, s, h)
        self.state = s
        self.time += dt
        return s


def thruster_update(forces: Sequence[float], command: Sequence[float], rate_limit: Sequence[float],
                    lag_gain: float, h: float) -> tuple[float, float, float]:
    """The acting forces one sub-step ``h`` [s] later: the lag (``lag_gain = 1 - exp(-h / T)``, 1 for
    none) towards the held command, then at most ``rate * h`` of change (``rate`` 0: no limit).
    The same arithmetic, in the same order, as ``thruster_update`` in ``plant_fmu/model.c``."""
    out = []
    for f, cmd, rate in zip(forces, command, rate_limit):
        nxt = cmd if lag_gain == 1.0 else f + lag_gain * (cmd - f)
        if rate > 0.0:
            step = rate * h
            if nxt > f + step:
                nxt = f + step
            if nxt < f - step:
                nxt = f - step
        out.append(nxt)
    return (out[0], out[1], out[2])


def substeps(dt: float, max_step: float) -> int:
    """Number of equal RK4 sub-steps so that none exceeds ``max_step`` (tolerant to round-off)."""
    # The 1e-9 slack keeps 0.01 / 0.0025 at 4 sub-steps despite round-off; the C model uses the same rule.
    return max(1, ceil(dt / max_step - 1e-9))
