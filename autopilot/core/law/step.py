"""One controller tick, compiled: pre-filter, latency, torques, steering priority, allocation, adaptation.

Where the allocation needs no solver (no actuators, or a layout with a closed form) the whole tick
is one call, :func:`controller_tick`; otherwise it is two calls around the allocation, so that a
layout without a closed form (the active-set solver, numpy) can be allocated by the caller in between:

* :func:`controller_begin`: the navigation pre-filter and the latency extrapolation (when on), the
  current estimate the design uses, the torque law (:func:`.torque.controller_eval`) and, with
  actuators, the steering priority;
* :func:`allocate_decoupled`: the allocation's fast path and a decoupled layout's closed form;
* :func:`controller_finish`: the adaptation (with the freeze of channels the allocation could not
  reproduce), and the current estimate's integral part.

Per controller, ``mem`` (:data:`N_MEM`) holds what persists between ticks: the pre-filter's state
and current (``beta``), the torques the actuators produced last tick, the current estimate.
"""

from __future__ import annotations

from math import cos, exp, sin

from numba import njit

from .allocation import CLOSED as ALLOC_CLOSED  # noqa: F401 - the results of allocate_decoupled
from .allocation import FAST as ALLOC_FAST
from .allocation import SOLVER as ALLOC_SOLVER
from .allocation import achieved_of
from .numerics import wrap_angle
from .plant import plant_rate
from .torque import (
    BAD_INPUT, G_ACT_LAG, G_AWARE, G_CAP_Q, G_CAP_R, G_CUR_MAX, G_CURRENT, G_DZ, G_FILTER_BW, G_LATENCY, G_LEAK,
    G_RHO_U,
    G_STEER, OK, adapt_channels, controller_eval, finite_sum, project_to_ball,
)

# mem slots: pre-filter started (0/1), its state (10) and beta (3), applied torques (3), the
# current estimate's integral part (3) and the estimate the design uses (3), the forces the
# thrusters produce by the pre-filter's lag model (3)
MEM_STARTED, MEM_FILTER, MEM_BETA, MEM_APPLIED, MEM_CINT, MEM_CNED, MEM_FORCE = 0, 1, 11, 14, 17, 20, 23
N_MEM = 26

# nominal 22-vector indices the steering priority reads: m11, m33 - m11, m11 - m22
NOM_M11, NOM_M33_M11, NOM_M11_M22 = 0, 6, 15



@njit(cache=True)
def lagged_forces(mem, lag_s, dt):
    """The forces the thrusters produced over the last tick, for a first-order lag ``lag_s`` [s]
    towards the torques applied over it (held): their mean over the tick; ``mem`` keeps the value
    at its end. ``lag_s = 0``: the applied torques themselves."""
    if lag_s <= 0.0:
        return mem[MEM_APPLIED], mem[MEM_APPLIED + 1], mem[MEM_APPLIED + 2]
    decay = exp(-dt / lag_s)
    mean_factor = (lag_s / dt) * (1.0 - decay)  # the mean of exp(-t / lag) over the tick
    mean = [0.0, 0.0, 0.0]
    for j in range(3):
        cmd, f = mem[MEM_APPLIED + j], mem[MEM_FORCE + j]
        mean[j] = cmd + (f - cmd) * mean_factor
        mem[MEM_FORCE + j] = cmd + (f - cmd) * decay
    return mean[0], mean[1], mean[2]


@njit(cache=True)
def nav_filter_update(meas, dt, nom, bw, mem, out, lag_s=0.0):
    """The pre-filter's estimate after the measurement ``meas`` (autopilot/core/navfilter.py):
    predict over the last tick with the nominal model under the applied torques (through the
    thrusters' lag ``lag_s`` [s] when it is known, :func:`lagged_forces`), then correct towards
    ``meas`` at bandwidths ``L_v = bw``, ``w_p = bw / 2``, ``w_a = bw``; ``out`` = the estimate,
    which ``mem`` keeps."""
    if mem[MEM_STARTED] == 0.0 or dt <= 0.0:
        for j in range(10):
            mem[MEM_FILTER + j] = meas[j]
            out[j] = meas[j]
        mem[MEM_STARTED] = 1.0
        return
    lv_bw, wp_bw, wa_bw = bw, 0.5 * bw, bw
    x = mem[MEM_FILTER:MEM_FILTER + 10]
    th, ps, u, v, w, q, r = x[3], x[4], x[5], x[6], x[7], x[8], x[9]
    d = out  # the model's rate first, then overwritten by the estimate
    f0, f1, f2 = lagged_forces(mem, lag_s, dt)
    plant_rate(x, f0, f1, f2, nom, 0.0, 0.0, 0.0, d)
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    k0 = cps * cth * u - sps * v + sth * cps * w
    k1 = sps * cth * u + cps * v + sth * sps * w
    k2 = -sth * u + cth * w
    lv, wp, wa = lv_bw * dt, wp_bw * dt, wa_bw * dt
    vel0 = (u + dt * d[5], v + dt * d[6], w + dt * d[7], q + dt * d[8], r + dt * d[9])
    for j in range(5):
        a = vel0[j]
        out[5 + j] = a + lv * (meas[5 + j] - a)
    kin = (k0, k1, k2)
    for i in range(3):
        pred = x[i] + dt * (kin[i] + mem[MEM_BETA + i])
        innov = meas[i] - pred
        out[i] = pred + 2.0 * wp * innov
        mem[MEM_BETA + i] = mem[MEM_BETA + i] + wp * wp_bw * innov
    th_pred = th + dt * q
    ps_pred = ps + dt * r / cth
    out[3] = th_pred + wa * (meas[3] - th_pred)
    out[4] = ps_pred + wa * wrap_angle(meas[4] - ps_pred)
    for j in range(10):
        mem[MEM_FILTER + j] = out[j]


@njit(cache=True)
def extrapolate(s, latency, nom, mem, beta_on, d):
    """``s`` moved forward by ``latency`` [s] along the nominal model under the applied torques, in
    place: one Euler step (positions with ``R nu + beta``, ``beta`` the pre-filter's current when
    ``beta_on``); ``d`` a work vector of 10."""
    b0 = mem[MEM_BETA] if beta_on else 0.0
    b1 = mem[MEM_BETA + 1] if beta_on else 0.0
    b2 = mem[MEM_BETA + 2] if beta_on else 0.0
    plant_rate(s, mem[MEM_APPLIED], mem[MEM_APPLIED + 1], mem[MEM_APPLIED + 2], nom, b0, b1, b2, d)
    for j in range(10):
        s[j] = s[j] + latency * d[j]


@njit(cache=True)
def current_total(gn, mem):
    """The current estimate the design uses: the pre-filter's ``beta`` (when it runs) plus the
    integral part, projected to the ball (docs/controller-current.md 3.6); kept in ``mem``."""
    if gn[G_FILTER_BW] > 0.0:
        c0, c1, c2 = project_to_ball(mem[MEM_BETA] + mem[MEM_CINT], mem[MEM_BETA + 1] + mem[MEM_CINT + 1],
                                     mem[MEM_BETA + 2] + mem[MEM_CINT + 2], gn[G_CUR_MAX])
    else:
        c0, c1, c2 = mem[MEM_CINT], mem[MEM_CINT + 1], mem[MEM_CINT + 2]
    mem[MEM_CNED], mem[MEM_CNED + 1], mem[MEM_CNED + 2] = c0, c1, c2


#: the steering priority brakes, saturated axis or not, once the Munk moment exceeds this many times
#: its ``steering_share`` of the capacity: gated on the saturation alone, the brake let go as soon as
#: the demand came back within capacity, the surge went to full thrust, the Munk moment took the
#: axis again (a +-12 kN relay at ~1 Hz that held a diving vehicle 100 m behind for the whole of
#: robustness run 5640; issue 19)
STEERING_ALWAYS = 2.0


@njit(cache=True)
def steering_priority(tau_u, tau_q, tau_r, s, gn, nominal):
    """Brake while a saturated yaw or pitch axis loses to the hull's Munk moment: the surge demand
    at most ``-m11 rho_u (u - u_safe)`` while the yaw or pitch demand is beyond capacity and its Munk
    moment (nominal coefficients) beyond ``steering_share`` of it, or, saturated or not, beyond
    :data:`STEERING_ALWAYS` times that. Returns ``(tau_u, braked)``."""
    u, v, w = s[5], s[6], s[7]
    cap_q, cap_r = gn[G_CAP_Q], gn[G_CAP_R]
    if u <= 0.0:
        return tau_u, False
    share = gn[G_STEER]
    excess = max(abs(nominal[NOM_M11_M22] * u * v) / (share * cap_r), abs(nominal[NOM_M33_M11] * u * w) / (share * cap_q))
    saturated = abs(tau_r) > cap_r or abs(tau_q) > cap_q
    if excess <= 1.0 or (excess <= STEERING_ALWAYS and not saturated):
        return tau_u, False
    brake = -nominal[NOM_M11] * gn[G_RHO_U] * (u - u / excess)
    if brake >= tau_u:
        return tau_u, False
    return brake, True


@njit(cache=True)
def controller_begin(meas, sd, sdd, dt, gn, nom, est, nominal, mem, Y, sig, terms, cur_rate, s, out):
    """The first half of a tick: ``s`` = the state the law sees (``meas`` filtered and
    extrapolated), the torques in ``out[0:3]``, ``out[3]`` 1 where the steering priority braked.
    Returns the status of :func:`.torque.controller_eval` (the filter does not start on a
    non-finite measurement)."""
    if not finite_sum(meas, 10):  # the test the Python facade made before the filter (one sum)
        return BAD_INPUT
    if gn[G_FILTER_BW] > 0.0:
        nav_filter_update(meas, dt, nom, gn[G_FILTER_BW], mem, s, gn[G_ACT_LAG])
    else:
        for j in range(10):
            s[j] = meas[j]
    if gn[G_LATENCY] > 0.0:
        extrapolate(s, gn[G_LATENCY], nom, mem, gn[G_FILTER_BW] > 0.0, out[4:14])
    cur = mem[MEM_CNED:MEM_CNED + 3]
    if gn[G_CURRENT] != 0.0 and gn[G_FILTER_BW] > 0.0:  # the filter has just moved its kinematic current
        current_total(gn, mem)
    status, tau_u, tau_q, tau_r = controller_eval(s, sd, sdd, gn, est, cur, Y, sig, terms, cur_rate)
    out[0], out[1], out[2], out[3] = tau_u, tau_q, tau_r, 0.0
    if status != OK:
        return status
    if gn[G_AWARE] != 0.0:
        tau_u, braked = steering_priority(tau_u, tau_q, tau_r, s, gn, nominal)
        out[0], out[3] = tau_u, 1.0 if braked else 0.0
    return OK


@njit(cache=True)
def allocate_decoupled(t0, t1, t2, K, B, lo, hi, axis, achieved):
    """The allocation's float paths (:func:`.allocation.linear_allocate`): ``ALLOC_FAST``,
    ``ALLOC_CLOSED`` (a decoupled layout's saturated closed form) or ``ALLOC_SOLVER`` (the
    active-set solver must decide); ``achieved`` = (X, M, N) for the first two."""
    how, _ = achieved_of(t0, t1, t2, K, B, lo, hi, axis, achieved)
    return how


@njit(cache=True)
def freeze_flags(demand, achieved, frozen):
    """``frozen[ch]`` = 1 where the actuators cannot reproduce channel ``ch``'s demand."""
    for ch in range(3):
        frozen[ch] = 1.0 if abs(demand[ch] - achieved[ch]) > 1e-6 * (1.0 + abs(demand[ch])) else 0.0


@njit(cache=True)
def controller_finish(est, lo, hi, gamma, nominal, Y, sig, frozen, dt, gn, mem, cur_rate, applied):
    """The second half of a tick (``dt > 0``): remember the ``applied`` torques, adapt the channels
    not ``frozen``, and (nothing frozen, current compensation on) integrate the current estimate.
    Returns ``(projection acted, any channel frozen)``."""
    for j in range(3):
        mem[MEM_APPLIED + j] = applied[j]
    clipped = adapt_channels(est, lo, hi, gamma, nominal, Y, sig, frozen, dt, gn[G_DZ], gn[G_LEAK])
    any_frozen = frozen[0] != 0.0 or frozen[1] != 0.0 or frozen[2] != 0.0
    if not any_frozen and gn[G_CURRENT] != 0.0:
        c0, c1, c2 = project_to_ball(mem[MEM_CINT] + dt * cur_rate[0], mem[MEM_CINT + 1] + dt * cur_rate[1],
                                     mem[MEM_CINT + 2] + dt * cur_rate[2], gn[G_CUR_MAX])
        mem[MEM_CINT], mem[MEM_CINT + 1], mem[MEM_CINT + 2] = c0, c1, c2
        current_total(gn, mem)
    return clipped, any_frozen


#: :func:`controller_tick`'s status when the allocation needs the active-set solver: the first half
#: has run, the caller allocates and finishes the tick (:func:`freeze_flags`, :func:`controller_finish`)
NEEDS_SOLVER = 100
#: :func:`controller_tick`'s ``flags``: the projection acted, a channel was frozen, the surge braked
FLAG_CLIPPED, FLAG_FROZEN, FLAG_BRAKED = 0, 1, 2


@njit(cache=True)
def controller_tick(meas, sd, sdd, dt, gn, nom, est, lo, hi, gamma, nominal, mem, Y, sig, terms, cur_rate, s, out,
                    aware, K, B, alo, ahi, axis, achieved, frozen, flags):
    """A whole tick in one call, the same steps as the two-call path: :func:`controller_begin`, then
    (``dt > 0``) the demand produced as it is (``aware`` False: no actuators) or by the closed-form
    allocation, the freeze of what the actuators cannot reproduce and of a braked surge, and
    :func:`controller_finish`. ``flags`` (FLAG_*) = 1.0 where true. Returns the status of
    :func:`controller_begin`, or :data:`NEEDS_SOLVER` after it."""
    flags[FLAG_CLIPPED] = flags[FLAG_FROZEN] = flags[FLAG_BRAKED] = 0.0
    status = controller_begin(meas, sd, sdd, dt, gn, nom, est, nominal, mem, Y, sig, terms, cur_rate, s, out)
    if status != OK or dt <= 0.0:
        return status
    if aware:
        if allocate_decoupled(out[0], out[1], out[2], K, B, alo, ahi, axis, achieved) == ALLOC_SOLVER:
            return NEEDS_SOLVER
        freeze_flags(out[:3], achieved, frozen)
    else:
        for j in range(3):
            achieved[j] = out[j]
            frozen[j] = 0.0
    if out[3] != 0.0:  # the surge law's torque was overridden: its gradient no longer describes tau_u
        frozen[0] = 1.0
        flags[FLAG_BRAKED] = 1.0
    clipped, any_frozen = controller_finish(est, lo, hi, gamma, nominal, Y, sig, frozen, dt, gn, mem, cur_rate,
                                            achieved)
    flags[FLAG_CLIPPED] = 1.0 if clipped else 0.0
    flags[FLAG_FROZEN] = 1.0 if any_frozen else 0.0
    return OK
