"""Loss of navigation: a blind ascent to the surface with what the vehicle still knows. No I/O.

Why not "actuators off": the plant (``plant_fmu/model.c``, ``autopilot/core/dynamics.py``) has no net
buoyancy in heave (``w' = (m11 u q - d33 w) / m33``): a vehicle left alone does not float up. Its
only restoring term is the pitch moment ``-G sin(theta)``, and with G = 69 N m it is weak against
the Munk moment ``(m33 - m11) u w``: linearised about steady surge ``u``, the pitch-heave motion is
unstable above a critical speed (0.37 m/s for the paper's vehicle, :func:`critical_speed`). With
the thrusters at zero the surge decays only with m11 / d11 = 44 s, so the vehicle keeps pitching
away, dives, and reaches the 90 degree singularity (issue 14, defect 7).

What the vehicle still knows is its last valid nav state and its model. :class:`BlindAscent`:

1. brakes the surge hard (``BRAKE_FRACTION`` of the surge capacity: the faster it leaves the
   unstable speeds the less the pitch can run away) to a fraction of the critical speed, where the
   pitch-heave motion is stable on its own;
2. commands the pitch moment ``G sin(theta_a)`` that holds the nose-up pitch ``theta_a`` in steady
   state (the restoring moment balances it), and surges at ``ascent_speed_mps`` (``tau_u = d11 u``):
   the vehicle climbs at ``u sin(theta_a)``;
3. adds a slow PD on the *dead-reckoned* pitch (the model integrated from the last state with the
   commands it sends), with the Munk moment of the prediction cancelled while it is large: it damps
   the transient of the first tens of seconds. As the prediction
   settles the PD fades and what remains is the constant, open-loop stable equilibrium, so errors
   in the prediction cannot build up into the command;
4. stops (zero forces) when the dead-reckoned depth reaches the surface.

Tested against the model with +-30 % mass, inertia, damping and restoring errors: pitch stays
below 0.9 rad and the vehicle rises (tests/test_daemon_navloss.py).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from autopilot.core.dynamics import derivatives, rk4_step
from autopilot.core.params import VehicleParams

BRAKE_FRACTION = 0.8          #: braking surge force, as a fraction of the surge capacity
SPEED_FRACTION = 0.6          #: ascent speed as a fraction of the critical speed
PITCH_PD_OMEGA_RADPS = 0.15   #: natural frequency of the PD on the dead-reckoned pitch [rad/s]
SURGE_GAIN_PER_S = 0.5        #: surge-speed feedback on the dead-reckoned speed [1/s]
#: Largest |pitch| [rad] the dead reckoning integrates from or to. The model's kinematics divide by
#: cos(theta) (``psi' = r / cos(theta)``): near 90 degrees one step throws psi to infinity and the next
#: ``cos(psi)`` raises (issue 20, defect 1). A prediction is worthless long before that.
MODEL_PITCH_DOMAIN_RAD = 1.4


def in_model_domain(state: Sequence[float]) -> bool:
    """``state`` is one the model may be integrated from: every entry finite, |pitch| inside the domain."""
    return all(math.isfinite(v) for v in state) and abs(state[3]) < MODEL_PITCH_DOMAIN_RAD


def predict(p: VehicleParams, state: Sequence[float], tau: Sequence[float], dt_s: float) -> tuple[float, ...]:
    """``state`` carried forward by ``dt_s`` [s] under the forces ``tau`` with the model; ``state`` itself
    when the inputs or the result leave the model's domain (:func:`in_model_domain`): a prediction that
    cannot be made is not made, and the best guess stays the last one that could."""
    state = tuple(state)
    if not in_model_domain(state) or not all(math.isfinite(v) for v in tau):
        return state
    tu, tq, tr = tau
    nxt = rk4_step(lambda _t, s: derivatives(s, tu, tq, tr, p), 0.0, state, dt_s)
    return nxt if in_model_domain(nxt) else state


def pitch_heave_matrix(p: VehicleParams, u_mps: float, theta_rad: float) -> np.ndarray:
    """Linearised (w, q, theta) dynamics about steady surge ``u_mps``, ``w = q = 0``, pitch ``theta_rad``."""
    return np.array([
        [-p.d33 / p.m33, p.m11 * u_mps / p.m33, 0.0],
        [(p.m33 - p.m11) * u_mps / p.m55, -p.d55 / p.m55, -p.G * math.cos(theta_rad) / p.m55],
        [0.0, 1.0, 0.0],
    ])


def critical_speed(p: VehicleParams, theta_rad: float, upper_mps: float = 10.0) -> float:
    """The surge speed [m/s] above which constant forces cannot hold the pitch (bisection)."""
    def stable(u: float) -> bool:
        return float(np.max(np.linalg.eigvals(pitch_heave_matrix(p, u, theta_rad)).real)) < 0.0

    if stable(upper_mps):
        return upper_mps
    lo, hi = 0.0, upper_mps
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


class BlindAscent:
    """The forces ``(tau_u [N], tau_q [N m], tau_r [N m])`` of a blind ascent, one call per tick."""

    def __init__(self, p: VehicleParams, last_state: Sequence[float], dt_s: float, pitch_rad: float,
                 tau_limits: Sequence[float], critical_speed_mps: float | None = None):
        """``critical_speed_mps``: :func:`critical_speed` at ``pitch_rad`` or a higher pitch (it falls
        as the pitch grows, so that is conservative); computed here when None (a few ms)."""
        self.p = p
        self.dt = float(dt_s)
        self.pitch_rad = float(pitch_rad)
        if critical_speed_mps is None:
            critical_speed_mps = critical_speed(p, pitch_rad)
        self.speed_mps = SPEED_FRACTION * critical_speed_mps
        self.limits = tuple(float(v) for v in tau_limits)
        self.predicted = tuple(float(v) for v in last_state)
        self.braking = self.predicted[5] > self.speed_mps
        self.surfaced = False

    def step(self) -> tuple[float, float, float]:
        """This tick's forces; advances the dead-reckoned state by one period with them."""
        x = self.predicted
        if self.surfaced or x[2] <= 0.0:
            self.surfaced = True
            return 0.0, 0.0, 0.0
        tau = self._forces(x)
        self.predicted = predict(self.p, x, tau, self.dt)
        return tau

    def _forces(self, x) -> tuple[float, float, float]:
        p, u = self.p, x[5]
        if self.braking and u <= self.speed_mps:
            self.braking = False
        if self.braking:
            tau_u = -BRAKE_FRACTION * self.limits[0]
        else:
            tau_u = p.d11 * self.speed_mps - SURGE_GAIN_PER_S * p.m11 * (u - self.speed_mps)
        wn = PITCH_PD_OMEGA_RADPS
        # cancel the (predicted) destabilising Munk moment only while braking from speed; after it the
        # moment is small and a wrong model would only add error
        munk = (p.m33 - p.m11) * u * x[7] if self.braking else 0.0
        tau_q = (p.G * math.sin(self.pitch_rad) + p.m55 * (wn * wn * (self.pitch_rad - x[3]) - 2.0 * wn * x[8])
                 - munk)
        return _clip(tau_u, self.limits[0]), _clip(tau_q, self.limits[1]), 0.0


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))
