"""5-DOF AUV dynamics (spec section A, eq. 3 of the paper) and a fixed-step RK4 integrator.

State ``s = (x, y, z, theta, psi, u, v, w, q, r)`` in NED / body axes, roll ignored. ``u, v, w`` are
the body velocities *through the water*. With an ocean current (NED water velocity, m/s) the
kinematics add the current: ``eta1' = J1(eta2) nu1 + v_current``; the damping and Coriolis/Munk
terms see the relative velocity (the state). With zero current this is exactly the paper's model.
The current is treated as constant over a step (irrotational, slowly varying), the usual
assumption for this form.

The equations are compiled once (``autopilot/core/law/plant.py``); this module is their Python
face. The C model in ``plant_fmu/`` implements the same equations term for term (the FMU must be
C), and tests hold the two equal.
"""

from __future__ import annotations

from math import ceil, expm1, isfinite
from typing import Callable, Sequence

import numpy as np

from .law import plant as law
from .params import VehicleParams
from .plant_actuators import PlantActuators

State = tuple[float, ...]


def params_row(p: VehicleParams) -> np.ndarray:
    """The parameters as the compiled model reads them (``law.plant`` M11 ... GG columns)."""
    return np.array([getattr(p, n) for n in p.names()], dtype=np.float64)


def derivatives(
    s: Sequence[float],
    tau_u: float,
    tau_q: float,
    tau_r: float,
    p: VehicleParams,
    current_ned: Sequence[float] = (0.0, 0.0, 0.0),
    actuators: PlantActuators | None = None,
    fin_angles: Sequence[float] = (),
) -> State:
    """Time derivative of the 10-state vector for body forces ``tau_u`` [N], ``tau_q``, ``tau_r`` [N m]
    (and, with ``actuators``, the fins at ``fin_angles`` [rad] and the net buoyancy)."""
    out = np.empty(10)
    sv = np.array(s, dtype=np.float64)
    if actuators is None:
        law.plant_rate(sv, tau_u, tau_q, tau_r, params_row(p), *current_ned, out)
    else:
        fins, settings = actuators.rows()
        angles = np.zeros(len(actuators.fins))
        angles[:len(fin_angles)] = fin_angles
        law.plant_rate_actuated(sv, tau_u, tau_q, tau_r, angles, fins, settings, params_row(p), *current_ned, out)
    return tuple(out.tolist())


def fin_moments(s: Sequence[float], actuators: PlantActuators, fin_angles: Sequence[float]) -> tuple[float, float]:
    """``(M, N)`` [N m]: the pitch and yaw moments of the plant's fins at ``fin_angles`` [rad] in state ``s``."""
    fins, settings = actuators.rows()
    return law.fin_moments(np.array(s, dtype=np.float64), np.array(fin_angles, dtype=np.float64), fins, settings)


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

    ``actuators`` (:class:`~autopilot.core.plant_actuators.PlantActuators`): fins (commanded by
    ``set_inputs(..., fin_cmd=...)``, their deflections in :attr:`fin_angles`), the propeller's
    thrust limit and the net buoyancy, as the FMU's parameters of the same meaning. None, or
    actuators with none of these, is the plant of before.
    """

    def __init__(self, params: VehicleParams, state0: Sequence[float], max_step: float = 0.0025,
                 thruster_time_constant: float = 0.0,
                 thruster_rate_limit: Sequence[float] = (0.0, 0.0, 0.0),
                 actuators: PlantActuators | None = None):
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
        self._p = params_row(params)
        self._wk = np.empty((5, 10))
        self.actuators = None if actuators is None or actuators.is_ideal else actuators
        n_fins = 0 if self.actuators is None else len(self.actuators.fins)
        #: the fins' deflections [rad] (servo outputs) and their commands, in the fins' order
        self.fin_angles: tuple[float, ...] = (0.0,) * n_fins
        self.fin_cmd: tuple[float, ...] = (0.0,) * n_fins
        if self.actuators is not None:
            self._fins, self._settings = self.actuators.rows()

    @property
    def has_thruster_dynamics(self) -> bool:
        return self.thruster_time_constant > 0.0 or any(self.thruster_rate_limit)

    def set_inputs(self, tau: Sequence[float], current_ned: Sequence[float] = (0.0, 0.0, 0.0),
                   fin_cmd: Sequence[float] | None = None) -> None:
        """The commanded forces [N, N m, N m], the current [m/s] and the fins' commands [rad] (held)."""
        self.tau = tuple(float(v) for v in tau)
        self.current_ned = tuple(float(v) for v in current_ned)
        if fin_cmd is not None:
            cmd = tuple(float(v) for v in fin_cmd)
            if len(cmd) != len(self.fin_cmd) or not all(isfinite(v) for v in cmd):
                raise ValueError(f"fin_cmd: expected {len(self.fin_cmd)} finite fin angles [rad], got {fin_cmd!r}")
            self.fin_cmd = cmd

    def step(self, dt: float) -> State:
        """Advance by ``dt`` [s] with the inputs held; returns the new state."""
        n = substeps(dt, self.max_step)
        s = np.array(self.state, dtype=np.float64)
        if self.actuators is not None:
            self._step_actuated(s, dt, n)
        elif self.has_thruster_dynamics:
            T = self.thruster_time_constant
            # the exact response of the lag to a held command over one sub-step (the FMU's expm1 form)
            gain = -expm1(-(dt / n) / T) if T > 0.0 else 1.0
            forces = np.array(self.forces, dtype=np.float64)
            law.plant_step_thrusters(s, forces, np.array(self.tau), np.array(self.thruster_rate_limit), gain,
                                     self._p, *self.current_ned, dt, n, self._wk)
            self.forces = tuple(forces.tolist())
        else:
            law.plant_step(s, *self.tau, self._p, *self.current_ned, dt, n, self._wk)
            self.forces = self.tau
        self.state = tuple(s.tolist())
        self.time += dt
        return self.state

    def _step_actuated(self, s: np.ndarray, dt: float, n: int) -> None:
        """One step with the true actuators (``law.plant.plant_step_actuated``)."""
        T, Ts = self.thruster_time_constant, self.actuators.servo_time_constant_s
        gain = -expm1(-(dt / n) / T) if T > 0.0 else 1.0
        servo_gain = -expm1(-(dt / n) / Ts) if Ts > 0.0 else 1.0
        forces, angles = np.array(self.forces, dtype=np.float64), np.array(self.fin_angles, dtype=np.float64)
        law.plant_step_actuated(s, forces, np.array(self.tau), np.array(self.thruster_rate_limit), gain, angles,
                                np.array(self.fin_cmd, dtype=np.float64), self._fins, self._settings, servo_gain,
                                self._p, *self.current_ned, dt, n, self._wk)
        self.forces = tuple(forces.tolist())
        self.fin_angles = tuple(angles.tolist())


def thruster_update(forces: Sequence[float], command: Sequence[float], rate_limit: Sequence[float],
                    lag_gain: float, h: float) -> tuple[float, float, float]:
    """The acting forces one sub-step ``h`` [s] later (``law.plant.thruster_update``)."""
    out = np.array(forces, dtype=np.float64)
    law.thruster_update(out, np.array(command, dtype=np.float64), np.array(rate_limit, dtype=np.float64), lag_gain, h)
    return (out[0].item(), out[1].item(), out[2].item())


def substeps(dt: float, max_step: float) -> int:
    """Number of equal RK4 sub-steps so that none exceeds ``max_step`` (tolerant to round-off)."""
    # The 1e-9 slack keeps 0.01 / 0.0025 at 4 sub-steps despite round-off; the C model uses the same rule.
    return max(1, ceil(dt / max_step - 1e-9))
