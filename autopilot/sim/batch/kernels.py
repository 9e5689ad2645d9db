"""numba kernels of the in-process closed loop: reference, controller, allocation fast path, plant.

A transcription of the scalar code, expression by expression and in the same operation order, so
that the compiled loop gives the same floats (IEEE-754 without fast-math: no reassociation, no
fused multiply-add): ``autopilot/core/virtual_controls.py`` (:func:`vc`), ``controller.py``
(:func:`controller_eval`, :func:`adapt`), ``reference.py`` (:func:`ref_rate`), ``dynamics.py``
(:func:`plant_rate`, the RK4 steps) and the float paths of ``allocation.allocate``
(:func:`fast_allocate`, :func:`saturated_allocate`). tests/test_batch_pinning.py pins every one of
them to the scalar code, bit for bit at random states and over whole runs; a change of the scalar
equations must be made here too (that test fails otherwise).

Per-run data are rows of 2-D float arrays (column indices below); ``advance`` flies every run of
the batch up to a step limit and stops a run early at a step whose allocation needs the scalar
active-set solver (a saturated demand on a coupled layout, or of an actuator-aware run; status
``PENDING``: Python solves it and the run resumes) or whose controller would raise (status
``FAILED``: the run is re-flown by the scalar harness for its exact error).
"""

from __future__ import annotations

import ctypes
import ctypes.util
from math import asin, copysign, cos, isfinite, pi, sin, sqrt, tanh

import llvmlite.binding
import numpy as np
from numba import njit, types

# CPython's ``float ** 2`` calls libm's pow, which is not always correctly rounded (about 1 in
# 1,000 squares differ from x * x by one ulp), and LLVM rewrites a pow it recognises into x * x:
# the kernels call libm's pow under a name LLVM does not know, so the metrics match bit for bit.
_LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
llvmlite.binding.add_symbol("autopilot_batch_libm_pow", ctypes.cast(_LIBM.pow, ctypes.c_void_p).value)
py_pow = types.ExternalFunction("autopilot_batch_libm_pow", types.float64(types.float64, types.float64))

# plant / nominal parameter columns (VehicleParams field order)
M11, M22, M33, M55, M66, D11, D22, D33, D55, D66, GG = range(11)
# reference columns: kind (0 paper, 1 commanded), then the torque law's settings
REF_KIND, SWITCH_T, CRUISE, CURVE_SIGN, SPEED, PITCH, YAW_RATE, K_U, WN, ZETA, K_R = range(11)
N_REF = 11
# gains columns
(G_D0, G_D1, G_D2, G_C1, G_C2, G_RHO_U, G_RHO_Q, G_RHO_R, G_FD, G_DZ, G_LEAK, G_SAT, G_LEVELS,
 G_KU, G_KQ, G_KR, G_CAP_Q, G_CAP_R) = range(18)
N_GAINS = 18
# world columns: current (NED), control period, plant and reference RK4 sub-step counts
W_CN, W_CE, W_CD, W_DT, W_NP, W_NR, W_LIMITS, W_AWARE, W_NAV = range(9)
# ... and the current's variation (ocean.CurrentVariation): on, mean speed, direction, period, amplitudes
W_VAR, W_SPEED, W_DIR, W_PERIOD, W_SPEED_AMP, W_DIR_AMP = range(9, 15)
N_WORLD = 15

RUNNING, PENDING, FAILED = 0, 1, 2
PITCH_GUARD = 1.40


@njit(cache=True)
def wrap_angle(a):
    """``virtual_controls.wrap_angle``: CPython's ``math.remainder(a, 2 pi)`` (exact, fmod based)."""
    y = 2.0 * pi
    absx = abs(a)
    m = absx % y
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * ((0.5 * (absx - m)) % y)
    r = copysign(1.0, a) * r
    return pi if r == -pi else r


@njit(cache=True)
def vc(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, d0, d1, d2, c1, c2):
    """``virtual_controls(..., full=True)`` as a flat tuple: ude, rde, qde, then the ErrorTerms
    fields xe, ye, ze, the, z1, z2, A1, B1, A2, B2, C2, dF1_dv, dF1_dw, dF2_dv, dF2_dw."""
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    cthd, sthd = cos(thd), sin(thd)
    tth = sth / cth
    dx, dy, dz = x - xd, y - yd, z - zd
    xe = cps * cth * dx + sps * cth * dy - sth * dz
    ye = -sps * dx + cps * dy
    ze = sth * cps * dx + sth * sps * dy + cth * dz
    the = th - thd
    xe2, ye2, ze2 = xe * xe, ye * ye, ze * ze
    Wsq = 1.0 + xe2 + ye2 + ze2
    W = sqrt(Wsq)
    W1 = sqrt(Wsq - d1 * d1 * ye2)
    W2 = sqrt(Wsq - d2 * d2 * ze2)
    z1 = pse + asin(d1 * ye / W)
    z2 = the - asin(d2 * ze / W)
    A1 = (1.0 - d1 * (cth * xe + sth * ze) / W1) / cth
    B1 = -d1 * xe * ye / (W1 * Wsq)
    A2 = 1.0 - d2 * xe / W2
    C2 = -d2 * tth * ye / W2
    B2 = d2 * xe * ze / (W2 * Wsq)
    cpe, spe = cos(pse), sin(pse)
    a0, a2 = cthd * ud + sthd * wd, -sthd * ud + cthd * wd
    b0, b1 = cpe * a0 + spe * vd, -spe * a0 + cpe * vd
    c_x, c_y, c_z = cth * b0 - sth * a2, b1, sth * b0 + cth * a2
    ex0 = ud - c_x + rd * ye - qd * ze
    ey0 = v - c_y - rd * (xe + tth * ze)
    ez0 = w - c_z + tth * rd * ye + qd * xe
    Wdot0_over_W = (xe * ex0 + ye * ey0 + ze * ez0) / Wsq
    k1, k2 = d1 / W1, d2 / W2
    F1 = rd * (1.0 / cth - 1.0 / cthd) + k1 * (ey0 - ye * Wdot0_over_W)
    F2 = -k2 * (ez0 - ze * Wdot0_over_W)
    W1mW = W1 - W
    ude = (
        -d0 * xe
        + ((W2 - W) + cth * cthd * W1mW) * ud
        - cth * d1 * vd * ye
        - (d2 * ze - cth * sthd * W1mW) * wd
    ) / W
    rde = (-c1 * z1 - B1 * ude - F1) / A1
    qde = (-c2 * z2 - C2 * rde - B2 * ude - F2) / A2
    yz = ye * ze / Wsq
    return (ude, rde, qde, xe, ye, ze, the, z1, z2, A1, B1, A2, B2, C2,
            k1 * (1.0 - ye2 / Wsq), -k1 * yz, k2 * yz, -k2 * (1.0 - ze2 / Wsq))


@njit(cache=True)
def g_factor(e):
    """``controller._g``: e / tanh(e), series below 1e-4."""
    if abs(e) < 1e-4:
        return 1.0 + e * e / 3.0
    return e / tanh(e)


@njit(cache=True)
def finite_sum(a, n):
    """``controller._checked``'s one test: the sum of the values, in order, is finite."""
    s = 0.0
    for j in range(n):
        s = s + a[j]
    return isfinite(s)


@njit(cache=True)
def controller_eval(s, sd, sdd, gn, est, Y, sig):
    """``AdaptiveController._evaluate`` (fast derivatives, no current estimate): fills the 22
    regressors ``Y`` and the 3 adaptation signals ``sig``; returns (ok, tau_u, tau_q, tau_r).
    ``ok`` False where the scalar controller raises (non-finite input, pitch guard, torque)."""
    if not (finite_sum(s, 10) and finite_sum(sd, 10) and finite_sum(sdd, 10)):
        return False, 0.0, 0.0, 0.0
    x, y, z, th, ps, u, v, w, q, r = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9]
    xd, yd, zd, thd, psd, ud, vd, wd, qd, rd = sd[0], sd[1], sd[2], sd[3], sd[4], sd[5], sd[6], sd[7], sd[8], sd[9]
    xdd, ydd, zdd, thdd, psdd = sdd[0], sdd[1], sdd[2], sdd[3], sdd[4]
    uddot, vddot, wddot, qddot, rddot = sdd[5], sdd[6], sdd[7], sdd[8], sdd[9]
    if abs(th) > PITCH_GUARD or abs(thd) > PITCH_GUARD:
        return False, 0.0, 0.0, 0.0
    d0, d1, d2, c1, c2 = gn[G_D0], gn[G_D1], gn[G_D2], gn[G_C1], gn[G_C2]
    pse = wrap_angle(ps - psd)
    e = vc(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, d0, d1, d2, c1, c2)
    ude, rde, qde = e[0], e[1], e[2]
    z1, z2, A1, B1, A2, B2, C2 = e[7], e[8], e[9], e[10], e[11], e[12], e[13]
    # virtual_control_derivatives, mode "fast"
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    xdot = cps * cth * u - sps * v + sth * cps * w
    ydot = sps * cth * u + cps * v + sth * sps * w
    zdot = -sth * u + cth * w
    thdot = q
    psdot = r / cth
    h = gn[G_FD]
    ep = vc(x + h * xdot, y + h * ydot, z + h * zdot, th + h * thdot, ps + h * psdot, v, w,
            xd + h * xdd, yd + h * ydd, zd + h * zdd, thd + h * thdd, psd + h * psdd,
            ud + h * uddot, vd + h * vddot, wd + h * wddot, qd + h * qddot, rd + h * rddot,
            pse + h * (psdot - psdd), d0, d1, d2, c1, c2)
    mh = -h
    em = vc(x + mh * xdot, y + mh * ydot, z + mh * zdot, th + mh * thdot, ps + mh * psdot, v, w,
            xd + mh * xdd, yd + mh * ydd, zd + mh * zdd, thd + mh * thdd, psd + mh * psdd,
            ud + mh * uddot, vd + mh * vddot, wd + mh * wddot, qd + mh * qddot, rd + mh * rddot,
            pse + mh * (psdot - psdd), d0, d1, d2, c1, c2)
    inv2h = 0.5 / h
    K_u = (ep[0] - em[0]) * inv2h
    K_r = (ep[1] - em[1]) * inv2h
    K_q = (ep[2] - em[2]) * inv2h
    pvr = -e[14] / A1
    pwr = -e[15] / A1
    pvq = (-C2 * pvr - e[16]) / A2
    pwq = (-C2 * pwr - e[17]) / A2
    ue_t = (u - ud) - ude
    qe_t = (q - qd) - qde
    re_t = (r - rd) - rde
    if gn[G_SAT] != 0.0 and gn[G_LEVELS] != 0.0:
        ku, kq, kr = gn[G_KU], gn[G_KQ], gn[G_KR]
        fb_u, fb_q, fb_r = ku * tanh(ue_t / ku), kq * tanh(qe_t / kq), kr * tanh(re_t / kr)
        gu, gq, gr = g_factor(ue_t / ku), g_factor(qe_t / kq), g_factor(re_t / kr)
        damp_u, damp_q, damp_r = u - fb_u, q - fb_q, r - fb_r
    elif gn[G_SAT] != 0.0:
        tu, tq, tr = tanh(ue_t), tanh(qe_t), tanh(re_t)
        gu, gq, gr = g_factor(ue_t), g_factor(qe_t), g_factor(re_t)
        fb_u, fb_q, fb_r = tu, tq, tr
        damp_u, damp_q, damp_r = u - tu, q - tq, r - tr
    else:
        gu = gq = gr = 1.0
        fb_u, fb_q, fb_r = ue_t, qe_t, re_t
        damp_u, damp_q, damp_r = ud + ude, qd + qde, rd + rde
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
        return False, 0.0, 0.0, 0.0
    return True, tau_u, tau_q, tau_r


@njit(cache=True)
def adapt(est, lo, hi, gamma, nominal, Y, j0, j1, error, dt, leak):
    """``_Channel.adapt`` on estimates ``j0:j1``: Euler step, then clip to the projection box."""
    k = -dt * error
    kl = -dt * leak
    for j in range(j0, j1):
        t = est[j]
        if leak == 0.0:
            raw = t + k * gamma[j] * Y[j]
        else:
            raw = t + k * gamma[j] * Y[j] + kl * (t - nominal[j])
        est[j] = lo[j] if raw < lo[j] else (hi[j] if raw > hi[j] else raw)


@njit(cache=True)
def dead_zone(signal, width):
    if signal > width:
        return signal - width
    if signal < -width:
        return signal + width
    return 0.0


@njit(cache=True)
def fast_allocate(t0, t1, t2, K, Brows, alo, ahi, out):
    """``allocation._fast_allocate`` of a fin-less layout: ``out`` = achieved (X, M, N); False
    where the unconstrained optimum leaves a limit or does not reproduce the demand."""
    n = K.shape[0]
    cmd = np.empty(n)
    for a in range(n):
        c = K[a, 0] * t0 + K[a, 1] * t1 + K[a, 2] * t2
        if c < alo[a] or c > ahi[a]:
            return False
        cmd[a] = c
    for row in range(3):
        acc = 0.0
        for a in range(n):
            acc = acc + Brows[row, a] * cmd[a]
        out[row] = acc
    if abs(t0 - out[0]) > 1e-6 * (1.0 + abs(t0)):
        return False
    if abs(t1 - out[1]) > 1e-6 * (1.0 + abs(t1)):
        return False
    if abs(t2 - out[2]) > 1e-6 * (1.0 + abs(t2)):
        return False
    return True


@njit(cache=True)
def saturated_allocate(t0, t1, t2, K, Brows, alo, ahi, axis, out):
    """``allocation._saturated_allocate`` of a decoupled layout (``axis[a]``: the axis actuator
    ``a`` serves): ``out`` = achieved (X, M, N); returns (solved, saturated), solved False where
    no limit is left (the active-set solver's case)."""
    n = K.shape[0]
    cmd = np.empty(n)
    out_u = out_q = out_r = False
    for a in range(n):
        c = K[a, 0] * t0 + K[a, 1] * t1 + K[a, 2] * t2
        cmd[a] = c
        if c < alo[a] or c > ahi[a]:
            if axis[a] == 0:
                out_u = True
            elif axis[a] == 1:
                out_q = True
            else:
                out_r = True
    if not (out_u or out_q or out_r):
        return False, False
    for a in range(n):
        i = axis[a]
        if (out_u and i == 0) or (out_q and i == 1) or (out_r and i == 2):
            ti = t0 if i == 0 else (t1 if i == 1 else t2)
            cmd[a] = ahi[a] if (K[a, i] > 0.0) == (ti > 0.0) else alo[a]
    for row in range(3):
        acc = 0.0
        for a in range(n):
            acc = acc + Brows[row, a] * cmd[a]
        out[row] = acc
    sat = (abs(t0 - out[0]) > 1e-6 * (1.0 + abs(t0)) or abs(t1 - out[1]) > 1e-6 * (1.0 + abs(t1))
           or abs(t2 - out[2]) > 1e-6 * (1.0 + abs(t2)))
    return True, sat


@njit(cache=True)
def current_ned(w, t):
    """``ocean.Current.ned(t)`` from a world row: (north, east, down) [m/s]."""
    if w[W_VAR] == 0.0:
        return w[W_CN], w[W_CE], w[W_CD]
    phase = sin(2.0 * pi * t / w[W_PERIOD])
    speed = w[W_SPEED] + w[W_SPEED_AMP] * phase
    direction = w[W_DIR] + w[W_DIR_AMP] * phase
    a = direction * (pi / 180.0)  # math.radians: x * (pi / 180)
    return speed * cos(a), speed * sin(a), 0.0


@njit(cache=True)
def plant_rate(s, tu, tq, tr, p, cn, ce, cd, out):
    """``dynamics.derivatives``."""
    th, ps, u, v, w, q, r = s[3], s[4], s[5], s[6], s[7], s[8], s[9]
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    out[0] = cps * cth * u - sps * v + sth * cps * w + cn
    out[1] = sps * cth * u + cps * v + sth * sps * w + ce
    out[2] = -sth * u + cth * w + cd
    out[3] = q
    out[4] = r / cth
    out[5] = (p[M22] * v * r - p[M33] * w * q - p[D11] * u + tu) / p[M11]
    out[6] = (-p[M11] * u * r - p[D22] * v) / p[M22]
    out[7] = (p[M11] * u * q - p[D33] * w) / p[M33]
    out[8] = ((p[M33] - p[M11]) * u * w - p[D55] * q - p[GG] * sth + tq) / p[M55]
    out[9] = ((p[M11] - p[M22]) * u * v - p[D66] * r + tr) / p[M66]


@njit(cache=True)
def ref_torques(t, sd, p, rc, t_step):
    """``PaperReferenceTorques`` / ``CommandedReferenceTorques`` (no depth schedule)."""
    zd, thd, ud, vd, wd, qd, rd = sd[2], sd[3], sd[5], sd[6], sd[7], sd[8], sd[9]
    if rc[REF_KIND] == 0.0:
        tau_u = rc[CRUISE] * p[D11] - (p[M22] * vd * rd - p[M33] * wd * qd)
        tau_q = -(p[M33] - p[M11]) * ud * wd + p[D55] * qd + p[GG] * sin(thd) - p[M55] * (thd + 0.2 * qd)
        tau_r = -(p[M11] - p[M22]) * ud * vd
        if t_step >= rc[SWITCH_T]:
            tau_r += 5.0 * sin(0.0061 * t) + rc[CURVE_SIGN] * 5.0 * cos(0.0061 * t)
        return tau_u, tau_q, tau_r
    theta_c = rc[PITCH]
    wn, zeta = rc[WN], rc[ZETA]
    tau_u = -p[M22] * vd * rd + p[M33] * wd * qd + p[D11] * ud + p[M11] * rc[K_U] * (rc[SPEED] - ud)
    tau_q = (
        -(p[M33] - p[M11]) * ud * wd + p[D55] * qd + p[GG] * sin(thd)
        + p[M55] * (-wn * wn * (thd - theta_c) - 2.0 * zeta * wn * qd)
    )
    tau_r = -(p[M11] - p[M22]) * ud * vd + p[D66] * rd + p[M66] * rc[K_R] * (rc[YAW_RATE] - rd)
    return tau_u, tau_q, tau_r


@njit(cache=True)
def ref_rate(t, sd, p, rc, t_step, out):
    """``VirtualVehicle.rate``: the nominal model under the reference torques, no current."""
    tu, tq, tr = ref_torques(t, sd, p, rc, t_step)
    plant_rate(sd, tu, tq, tr, p, 0.0, 0.0, 0.0, out)


@njit(cache=True)
def _rk4_combine(s, h, k1, k2, k3, k4):
    h6 = h / 6.0
    for j in range(10):
        s[j] = s[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True)
def plant_step(s, tu, tq, tr, p, cn, ce, cd, dt, n, wk):
    """``PythonPlant.step``: ``n`` RK4 sub-steps of ``dt / n``; ``wk`` a (5, 10) work array."""
    h = dt / n
    h2 = 0.5 * h
    k1, k2, k3, k4, tmp = wk[0], wk[1], wk[2], wk[3], wk[4]
    for _ in range(n):
        plant_rate(s, tu, tq, tr, p, cn, ce, cd, k1)
        for j in range(10):
            tmp[j] = s[j] + h2 * k1[j]
        plant_rate(tmp, tu, tq, tr, p, cn, ce, cd, k2)
        for j in range(10):
            tmp[j] = s[j] + h2 * k2[j]
        plant_rate(tmp, tu, tq, tr, p, cn, ce, cd, k3)
        for j in range(10):
            tmp[j] = s[j] + h * k3[j]
        plant_rate(tmp, tu, tq, tr, p, cn, ce, cd, k4)
        _rk4_combine(s, h, k1, k2, k3, k4)


@njit(cache=True)
def ref_step(sd, time, p, rc, dt, n, wk, k1_given=False):
    """``VirtualVehicle.advance``; returns the new reference time (accumulated like ``self.time``).
    ``k1_given``: ``wk[0]`` already holds the rate at (``time``, ``sd``), the sample's exact rate
    (the same call on the same inputs, so the same floats): the first sub-step reuses it."""
    h = dt / n
    h2 = 0.5 * h
    k1, k2, k3, k4, tmp = wk[0], wk[1], wk[2], wk[3], wk[4]
    for i in range(n):
        t0 = time + i * h
        if i > 0 or not k1_given:
            ref_rate(t0, sd, p, rc, t0, k1)
        for j in range(10):
            tmp[j] = sd[j] + h2 * k1[j]
        ref_rate(t0 + h2, tmp, p, rc, t0, k2)
        for j in range(10):
            tmp[j] = sd[j] + h2 * k2[j]
        ref_rate(t0 + h2, tmp, p, rc, t0, k3)
        for j in range(10):
            tmp[j] = sd[j] + h * k3[j]
        ref_rate(t0 + h, tmp, p, rc, t0, k4)
        _rk4_combine(sd, h, k1, k2, k3, k4)
    return time + dt
