"""The torque laws, their regressors, the adaptation with projection and the current estimate (spec D, E).

Arrays (float64): the state ``s``, reference ``sd`` and its exact rate ``sdd`` (10 each, the plant
state's layout); the gains row ``gn`` (columns ``G_*`` below); the 22 estimates ``est`` in
regressor order (surge 0:5, pitch 5:14, yaw 14:22) with their projection box ``lo, hi``,
adaptation gains ``gamma`` and nominal values ``nominal``; the current estimate ``cur`` (NED, 3).
"""

from __future__ import annotations

from math import isfinite, sin, sqrt, tanh

from numba import njit

from .kinematics import body_to_ned_rates, virtual_controls, virtual_controls_current, vw_partials
from .numerics import PITCH_SINGULARITY_GUARD_RAD, py_pow, wrap_angle

# gains-row columns: the kinematic gains, feedback gains, derivative step, dead zone, leakage;
# saturated law (0/1), actuator-aware levels (0/1) and their k per axis; the pitch and yaw capacity;
# central differences for the v/w partials (0/1); current compensation (0/1), its gain and radius;
# actuator-aware (0/1) and the steering share; the pre-filter's bandwidth [1/s] (0: off), the
# navigation latency it compensates [s] (0: off) and the thrusters' lag it models [s] (0: none)
(G_D0, G_D1, G_D2, G_C1, G_C2, G_RHO_U, G_RHO_Q, G_RHO_R, G_FD, G_DZ, G_LEAK, G_SAT, G_LEVELS,
 G_KU, G_KQ, G_KR, G_CAP_Q, G_CAP_R, G_CENTRAL, G_CURRENT, G_CUR_GAIN, G_CUR_MAX,
 G_AWARE, G_STEER, G_FILTER_BW, G_LATENCY, G_ACT_LAG) = range(27)
N_GAINS = 27

#: channel slices of the 22 estimates (surge, pitch, yaw)
CHANNELS = ((0, 5), (5, 14), (14, 22))
#: ``controller_eval`` status codes
OK, BAD_INPUT, PITCH_GUARD, BAD_TORQUE = 0, 1, 2, 3
#: the ``terms`` output: ErrorTerms' fields, then the velocity errors minus their virtual controls
N_TERMS = 22
#: step used by the central differences in v and w (``G_CENTRAL``) [m/s]
VW_STEP = 1e-4


@njit(cache=True)
def g_factor(e):
    """``g(e) = e / tanh(e)``, smooth, ``g(0) = 1`` (series below 1e-4 where the ratio loses digits)."""
    if abs(e) < 1e-4:
        return 1.0 + e * e / 3.0
    return e / tanh(e)


@njit(cache=True)
def finite_sum(a, n):
    """One finiteness test of ``a[:n]``: the sum of the values, in order, is finite."""
    s = 0.0
    for j in range(n):
        s = s + a[j]
    return isfinite(s)


@njit(cache=True)
def dead_zone(signal, width):
    """Continuous dead zone: zero inside ``+-width``, shifted by ``width`` outside (no jump)."""
    if signal > width:
        return signal - width
    if signal < -width:
        return signal + width
    return 0.0


@njit(cache=True)
def projected_current_rate(c0, c1, c2, r0, r1, r2, radius):
    """Ball projection of the rate ``r`` of the estimate ``c``: on the sphere, the outward radial part is removed."""
    n2 = py_pow(c0, 2.0) + py_pow(c1, 2.0) + py_pow(c2, 2.0)
    dot = c0 * r0 + c1 * r1 + c2 * r2
    if n2 >= radius * radius and dot > 0.0:
        k = dot / n2
        return r0 - k * c0, r1 - k * c1, r2 - k * c2
    return r0, r1, r2


@njit(cache=True)
def current_estimate_rate(c0, c1, c2, dx, dy, dz, gain, radius):
    """``Vh' = Proj(gain (p - pd) / (1 + |p - pd|^2))`` [m/s^2] for the NED position error [m]."""
    k = gain / (1.0 + dx * dx + dy * dy + dz * dz)
    return projected_current_rate(c0, c1, c2, k * dx, k * dy, k * dz, radius)


@njit(cache=True)
def project_to_ball(c0, c1, c2, radius):
    """``c`` scaled back onto the ball ``|c| <= radius`` if it lies outside."""
    n2 = c0 * c0 + c1 * c1 + c2 * c2
    if n2 <= radius * radius:
        return c0, c1, c2
    k = radius / sqrt(n2)
    return c0 * k, c1 * k, c2 * k


@njit(cache=True)
def _vc_along(s, sd, sdd, gn, pse, k, xdot, ydot, zdot, thdot, psdot, dv, dw, cur, cur_rate):
    """The virtual controls at the state moved by ``k`` seconds along the known field (and by ``dv,
    dw`` in v, w); with a current estimate, the estimate moves along its rate, re-evaluated there.
    ``k = 0`` (and ``dv = dw = 0``) evaluates at the operating point itself: no ``+ 0.0``, which
    would turn a ``-0.0`` into ``+0.0``."""
    v = s[6] if dv == 0.0 else s[6] + dv
    w = s[7] if dw == 0.0 else s[7] + dw
    if k == 0.0:
        args = (s[0], s[1], s[2], s[3], s[4], v, w, sd[0], sd[1], sd[2], sd[3], sd[4], sd[5], sd[6], sd[7],
                sd[8], sd[9], pse, gn[G_D0], gn[G_D1], gn[G_D2], gn[G_C1], gn[G_C2])
    else:
        args = (s[0] + k * xdot, s[1] + k * ydot, s[2] + k * zdot, s[3] + k * thdot, s[4] + k * psdot, v, w,
                sd[0] + k * sdd[0], sd[1] + k * sdd[1], sd[2] + k * sdd[2], sd[3] + k * sdd[3],
                sd[4] + k * sdd[4], sd[5] + k * sdd[5], sd[6] + k * sdd[6], sd[7] + k * sdd[7],
                sd[8] + k * sdd[8], sd[9] + k * sdd[9], pse + k * (psdot - sdd[4]),
                gn[G_D0], gn[G_D1], gn[G_D2], gn[G_C1], gn[G_C2])
    if gn[G_CURRENT] == 0.0:
        return virtual_controls(*args)
    if k == 0.0:
        c0, c1, c2 = cur[0], cur[1], cur[2]
        r0, r1, r2 = cur_rate[0], cur_rate[1], cur_rate[2]
    else:
        c0, c1, c2 = cur[0] + k * cur_rate[0], cur[1] + k * cur_rate[1], cur[2] + k * cur_rate[2]
        r0, r1, r2 = current_estimate_rate(c0, c1, c2, s[0] + k * xdot - sd[0] - k * sdd[0],
                                           s[1] + k * ydot - sd[1] - k * sdd[1],
                                           s[2] + k * zdot - sd[2] - k * sdd[2], gn[G_CUR_GAIN], gn[G_CUR_MAX])
    return virtual_controls_current(*args, c0, c1, c2, r0, r1, r2, sdd[3], sdd[5], sdd[7])


@njit(cache=True)
def _derivatives(s, sd, sdd, gn, pse, e, xdot, ydot, zdot, thdot, psdot, cur, cur_rate):
    """``(K_u, K_r, K_q, P_v,r, P_w,r, P_v,q, P_w,q)`` of spec D.2 / E: ``K`` the derivative of
    ``(ude, rde, qde)`` along the known vector field (pose rates from the measured velocities, exact
    reference rates, ``v' = w' = 0``) by a central difference of step ``gn[G_FD]``; ``P`` the
    partials in v and w, closed form, or (``G_CENTRAL``) central differences of step :data:`VW_STEP`."""
    h = gn[G_FD]
    ep = _vc_along(s, sd, sdd, gn, pse, h, xdot, ydot, zdot, thdot, psdot, 0.0, 0.0, cur, cur_rate)
    em = _vc_along(s, sd, sdd, gn, pse, -h, xdot, ydot, zdot, thdot, psdot, 0.0, 0.0, cur, cur_rate)
    inv2h = 0.5 / h
    K_u, K_r, K_q = (ep[0] - em[0]) * inv2h, (ep[1] - em[1]) * inv2h, (ep[2] - em[2]) * inv2h
    if gn[G_CENTRAL] == 0.0:
        pvr, pwr, pvq, pwq = vw_partials(e[9], e[13], e[11], e[14], e[15], e[16], e[17])
        return K_u, K_r, K_q, pvr, pwr, pvq, pwq
    hv = VW_STEP
    evp = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, hv, 0.0, cur, cur_rate)
    evm = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, -hv, 0.0, cur, cur_rate)
    ewp = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, 0.0, hv, cur, cur_rate)
    ewm = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, 0.0, -hv, cur, cur_rate)
    kk = 0.5 / hv
    return (K_u, K_r, K_q, (evp[1] - evm[1]) * kk, (ewp[1] - ewm[1]) * kk, (evp[2] - evm[2]) * kk,
            (ewp[2] - ewm[2]) * kk)


@njit(cache=True)
def virtual_control_derivatives(s, sd, sdd, gn, cur, cur_rate):
    """The derivatives :func:`controller_eval` uses, at ``(s, sd, sdd)``, given the current
    estimate ``cur`` and its rate ``cur_rate`` (zeros without current compensation)."""
    th, ps = s[3], s[4]
    pse = wrap_angle(ps - sd[4])
    xdot, ydot, zdot, thdot, psdot = body_to_ned_rates(th, ps, s[5], s[6], s[7], s[8], s[9])
    if gn[G_CURRENT] != 0.0:
        xdot, ydot, zdot = xdot + cur[0], ydot + cur[1], zdot + cur[2]
    e = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, 0.0, 0.0, cur, cur_rate)
    return _derivatives(s, sd, sdd, gn, pse, e, xdot, ydot, zdot, thdot, psdot, cur, cur_rate)


@njit(cache=True)
def controller_eval(s, sd, sdd, gn, est, cur, Y, sig, terms, cur_rate):
    """The torques for the state ``s`` and reference ``(sd, sdd)``, pure in the estimates.

    Fills the 22 regressors ``Y``, the 3 adaptation signals ``sig``, ``terms`` (:data:`N_TERMS`)
    and, with current compensation, the current estimate's rate ``cur_rate``. Returns
    ``(status, tau_u [N], tau_q [N m], tau_r [N m])``; status :data:`OK` or the reason it refuses.
    Virtual-control derivatives (spec E): the known part by a central difference of step
    ``gn[G_FD]`` along the known vector field; the v/w partials in closed form (or by central
    differences, ``G_CENTRAL``).
    """
    if not (finite_sum(s, 10) and finite_sum(sd, 10) and finite_sum(sdd, 10)):
        return BAD_INPUT, 0.0, 0.0, 0.0
    th, ps, u, v, w, q, r = s[3], s[4], s[5], s[6], s[7], s[8], s[9]
    if abs(th) > PITCH_SINGULARITY_GUARD_RAD or abs(sd[3]) > PITCH_SINGULARITY_GUARD_RAD:
        return PITCH_GUARD, 0.0, 0.0, 0.0
    ud, qd, rd = sd[5], sd[8], sd[9]
    pse = wrap_angle(ps - sd[4])
    xdot, ydot, zdot, thdot, psdot = body_to_ned_rates(th, ps, u, v, w, q, r)
    current = gn[G_CURRENT] != 0.0
    cur_rate[0] = cur_rate[1] = cur_rate[2] = 0.0
    if current:
        r0, r1, r2 = current_estimate_rate(cur[0], cur[1], cur[2], s[0] - sd[0], s[1] - sd[1], s[2] - sd[2],
                                           gn[G_CUR_GAIN], gn[G_CUR_MAX])
        cur_rate[0], cur_rate[1], cur_rate[2] = r0, r1, r2
        # the known field moves the vehicle with the estimated water as well
        xdot, ydot, zdot = xdot + cur[0], ydot + cur[1], zdot + cur[2]
    e = _vc_along(s, sd, sdd, gn, pse, 0.0, xdot, ydot, zdot, thdot, psdot, 0.0, 0.0, cur, cur_rate)
    ude, rde, qde = e[0], e[1], e[2]
    z1, z2, A1, B1, A2, B2, C2 = e[7], e[8], e[9], e[10], e[11], e[12], e[13]
    K_u, K_r, K_q, pvr, pwr, pvq, pwq = _derivatives(s, sd, sdd, gn, pse, e, xdot, ydot, zdot, thdot, psdot,
                                                     cur, cur_rate)
    ue_t = (u - ud) - ude
    qe_t = (q - qd) - qde
    re_t = (r - rd) - rde
    if gn[G_SAT] != 0.0 and gn[G_LEVELS] != 0.0:
        # k tanh(e / k): the same law with its level set by the actuators (V3 with m k^2 lncosh(e / k))
        ku, kq, kr = gn[G_KU], gn[G_KQ], gn[G_KR]
        fb_u, fb_q, fb_r = ku * tanh(ue_t / ku), kq * tanh(qe_t / kq), kr * tanh(re_t / kr)
        gu, gq, gr = g_factor(ue_t / ku), g_factor(qe_t / kq), g_factor(re_t / kr)
        damp_u, damp_q, damp_r = u - fb_u, q - fb_q, r - fb_r
    elif gn[G_SAT] != 0.0:
        fb_u, fb_q, fb_r = tanh(ue_t), tanh(qe_t), tanh(re_t)
        gu, gq, gr = g_factor(ue_t), g_factor(qe_t), g_factor(re_t)
        damp_u, damp_q, damp_r = u - fb_u, q - fb_q, r - fb_r
    else:
        gu = gq = gr = 1.0
        fb_u, fb_q, fb_r = ue_t, qe_t, re_t
        damp_u, damp_q, damp_r = ud + ude, qd + qde, rd + rde
    uddot, qddot, rddot = sdd[5], sdd[8], sdd[9]
    Y[0] = -gn[G_RHO_U] * fb_u + uddot + K_u - B1 * z1 * gu
    Y[1] = -v * r
    Y[2] = w * q
    Y[3] = damp_u
    Y[4] = -B2 * z2 * gu
    Y[5] = -gn[G_RHO_Q] * fb_q + qddot + K_q
    Y[6] = -u * w
    Y[7] = damp_q
    Y[8] = sin(th)
    Y[9] = -pvq * u * r
    Y[10] = -pvq * v
    Y[11] = pwq * u * q
    Y[12] = -pwq * w
    Y[13] = -A2 * z2 * gq
    Y[14] = -gn[G_RHO_R] * fb_r + rddot + K_r - C2 * z2 * gr
    Y[15] = -u * v
    Y[16] = damp_r
    Y[17] = -pvr * u * r
    Y[18] = -pvr * v
    Y[19] = pwr * u * q
    Y[20] = -pwr * w
    Y[21] = -A1 * z1 * gr
    sig[0], sig[1], sig[2] = fb_u, fb_q, fb_r
    # terms: xe ye ze the pse z1 z2 A1 B1 A2 B2 C2 ude rde qde dF1_dv dF1_dw dF2_dv dF2_dw, ue~ qe~ re~
    terms[0], terms[1], terms[2], terms[3], terms[4] = e[3], e[4], e[5], e[6], pse
    for j in range(7):
        terms[5 + j] = e[7 + j]
    terms[12], terms[13], terms[14] = ude, rde, qde
    for j in range(4):
        terms[15 + j] = e[14 + j]
    terms[19], terms[20], terms[21] = ue_t, qe_t, re_t
    tau_u = 0.0
    for j in range(0, 5):
        tau_u = tau_u + est[j] * Y[j]
    tau_q = 0.0
    for j in range(5, 14):
        tau_q = tau_q + est[j] * Y[j]
    tau_r = 0.0
    for j in range(14, 22):
        tau_r = tau_r + est[j] * Y[j]
    if not (isfinite(tau_u) and isfinite(tau_q) and isfinite(tau_r)):
        return BAD_TORQUE, tau_u, tau_q, tau_r
    return OK, tau_u, tau_q, tau_r


@njit(cache=True)
def adapt(est, lo, hi, gamma, nominal, Y, j0, j1, error, dt, leak):
    """Euler step of ``theta_hat' = Proj(-Gamma Y error)`` on estimates ``j0:j1``, with
    sigma-modification ``leak`` [1/s] towards ``nominal``; True where the projection acted.

    For a diagonal Gamma and a box, "zero the rate at a face it points out of" followed by "clip
    to the box" is the same as clipping the Euler update, which is what this does."""
    k = -dt * error
    kl = -dt * leak
    clipped = False
    for j in range(j0, j1):
        t = est[j]
        if leak == 0.0:
            raw = t + k * gamma[j] * Y[j]
        else:
            raw = t + k * gamma[j] * Y[j] + kl * (t - nominal[j])
        new = lo[j] if raw < lo[j] else (hi[j] if raw > hi[j] else raw)
        clipped = clipped or new != raw
        est[j] = new
    return clipped


@njit(cache=True)
def adapt_channels(est, lo, hi, gamma, nominal, Y, sig, frozen, dt, deadzone, leak):
    """One adaptation step of every channel not ``frozen`` (3 flags), with the dead zone on its
    error signal; True where the projection acted on one of them."""
    clipped = False
    for ch in range(3):
        if frozen[ch] != 0.0:
            continue
        e = sig[ch]
        if deadzone > 0.0:
            e = dead_zone(e, deadzone)
        j0, j1 = CHANNELS[ch]
        clipped = adapt(est, lo, hi, gamma, nominal, Y, j0, j1, e, dt, leak) or clipped
    return clipped
