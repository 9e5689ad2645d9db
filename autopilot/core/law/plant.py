"""The vehicle model (spec A), its RK4 integration, the ocean current and the reference torques, compiled.

Parameter rows ``p`` hold :class:`autopilot.core.params.VehicleParams` in field order (columns
below); the reference-settings row ``rc`` the reference torque law's kind and settings; the world
row ``w`` the ocean current (``W_*``). The state is ``(x, y, z, theta, psi, u, v, w, q, r)``.
"""

from __future__ import annotations

from math import atan2, cos, exp, pi, sin, tanh

from numba import njit

# plant / nominal parameter columns (VehicleParams field order)
M11, M22, M33, M55, M66, D11, D22, D33, D55, D66, GG = range(11)
# reference columns: kind (0 paper, 1 commanded), then the torque law's settings (the depth law's
# pitch limit and gain act while the depth schedule, an (m, 2) array of (t_start, z_cmd), is not empty)
REF_KIND, SWITCH_T, CRUISE, CURVE_SIGN, SPEED, PITCH, YAW_RATE, K_U, WN, ZETA, K_R, THETA_MAX, K_Z = range(13)
N_REF = 13
# world columns: current (NED), control period, plant and reference RK4 sub-step counts, limits,
# awareness, navigation errors (flags) ...
W_CN, W_CE, W_CD, W_DT, W_NP, W_NR, W_LIMITS, W_AWARE, W_NAV = range(9)
# ... and the current's variation (ocean.CurrentVariation): on, mean speed, direction, period, amplitudes;
# thruster dynamics (0/1), the lag's gain per plant sub-step, rate limits (surge, pitch, yaw: 3 columns)
W_VAR, W_SPEED, W_DIR, W_PERIOD, W_SPEED_AMP, W_DIR_AMP, W_THRUST, W_TLAG, W_TRATE = range(9, 18)
# ... and the bound of the "converged" settle time [m] (after the 3 rate-limit columns)
W_CONV = 20
N_WORLD = 21
# the true plant's actuators (autopilot/core/plant_actuators.py, PlantActuators.rows): fin row
# columns and settings row columns
F_X, F_LY, F_LZ, F_LIFT, F_SLOPE, F_MAX = range(6)
A_STALL, A_SHARP, A_CN90, A_SERVO_T, A_SERVO_RATE, A_THRUST_MAX, A_BUOY = range(7)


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
    """``out`` = the time derivative of the 10-state ``s`` for body forces ``tu`` [N], ``tq, tr``
    [N m] and the NED current ``(cn, ce, cd)`` [m/s] (spec A; the current enters the kinematics)."""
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
def pitch_command(rc, sched, t_step, zd):
    """The commanded law's theta_c [rad]: ``PITCH``, or with a depth schedule
    ``-theta_max tanh(k_z (z_cmd - zd))``, ``z_cmd`` the last entry started by ``t_step`` [s]."""
    if sched.shape[0] == 0:
        return rc[PITCH]
    z_cmd = sched[0, 1]
    for i in range(sched.shape[0]):
        if t_step >= sched[i, 0]:
            z_cmd = sched[i, 1]
    return -rc[THETA_MAX] * tanh(rc[K_Z] * (z_cmd - zd))


@njit(cache=True)
def ref_torques(t, sd, p, rc, sched, t_step):
    """The reference torques at ``(t, sd)`` (spec F, F.2): the paper's eq. (37), or the commanded
    model-cancelling law driving ``ud -> U``, ``thd -> theta_c``, ``rd -> r_c``; discrete branches
    (the paper's switch, the depth schedule) are chosen at the step start ``t_step``."""
    zd, thd, ud, vd, wd, qd, rd = sd[2], sd[3], sd[5], sd[6], sd[7], sd[8], sd[9]
    if rc[REF_KIND] == 0.0:
        tau_u = rc[CRUISE] * p[D11] - (p[M22] * vd * rd - p[M33] * wd * qd)
        tau_q = -(p[M33] - p[M11]) * ud * wd + p[D55] * qd + p[GG] * sin(thd) - p[M55] * (thd + 0.2 * qd)
        tau_r = -(p[M11] - p[M22]) * ud * vd
        if t_step >= rc[SWITCH_T]:
            tau_r += 5.0 * sin(0.0061 * t) + rc[CURVE_SIGN] * 5.0 * cos(0.0061 * t)
        return tau_u, tau_q, tau_r
    theta_c = pitch_command(rc, sched, t_step, zd)
    wn, zeta = rc[WN], rc[ZETA]
    tau_u = -p[M22] * vd * rd + p[M33] * wd * qd + p[D11] * ud + p[M11] * rc[K_U] * (rc[SPEED] - ud)
    tau_q = (
        -(p[M33] - p[M11]) * ud * wd + p[D55] * qd + p[GG] * sin(thd)
        + p[M55] * (-wn * wn * (thd - theta_c) - 2.0 * zeta * wn * qd)
    )
    tau_r = -(p[M11] - p[M22]) * ud * vd + p[D66] * rd + p[M66] * rc[K_R] * (rc[YAW_RATE] - rd)
    return tau_u, tau_q, tau_r


@njit(cache=True)
def ref_rate(t, sd, p, rc, sched, t_step, out):
    """``out`` = the reference's exact rate: the nominal model under the reference torques, no current."""
    tu, tq, tr = ref_torques(t, sd, p, rc, sched, t_step)
    plant_rate(sd, tu, tq, tr, p, 0.0, 0.0, 0.0, out)


@njit(cache=True)
def _rk4_combine(s, h, k1, k2, k3, k4):
    h6 = h / 6.0
    for j in range(10):
        s[j] = s[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True)
def plant_step(s, tu, tq, tr, p, cn, ce, cd, dt, n, wk):
    """The plant over one communication step ``dt`` [s]: ``n`` RK4 sub-steps of ``dt / n`` with the
    forces and current held; ``s`` advanced in place, ``wk`` a (5, 10) work array."""
    h = dt / n
    unused = wk[0, :0]  # the paper's plant reads no fin: empty views stand for them
    for _ in range(n):
        _rk4_substep(s, tu, tq, tr, False, unused, wk[:0, :6], unused, p, cn, ce, cd, h, wk)


@njit(cache=True)
def _rate(s, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, out):
    """:func:`plant_rate_actuated` when ``actuated``, else :func:`plant_rate`."""
    if actuated:
        plant_rate_actuated(s, tu, tq, tr, angles, fins, a, p, cn, ce, cd, out)
    else:
        plant_rate(s, tu, tq, tr, p, cn, ce, cd, out)


@njit(cache=True)
def _rk4_substep(s, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, h, wk):
    """One RK4 step ``h`` [s] of :func:`_rate` with the forces, fins and current held, ``s`` in place."""
    h2 = 0.5 * h
    k1, k2, k3, k4, tmp = wk[0], wk[1], wk[2], wk[3], wk[4]
    _rate(s, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, k1)
    for j in range(10):
        tmp[j] = s[j] + h2 * k1[j]
    _rate(tmp, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, k2)
    for j in range(10):
        tmp[j] = s[j] + h2 * k2[j]
    _rate(tmp, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, k3)
    for j in range(10):
        tmp[j] = s[j] + h * k3[j]
    _rate(tmp, tu, tq, tr, actuated, angles, fins, a, p, cn, ce, cd, k4)
    _rk4_combine(s, h, k1, k2, k3, k4)


@njit(cache=True)
def ref_step(sd, time, p, rc, sched, dt, n, wk, k1_given=False):
    """The reference over ``dt`` [s] (``n`` RK4 sub-steps, ``sd`` in place); returns the new time.
    ``k1_given``: ``wk[0]`` already holds the rate at (``time``, ``sd``), the sample's exact rate
    (the same call on the same inputs, so the same floats): the first sub-step reuses it."""
    h = dt / n
    h2 = 0.5 * h
    k1, k2, k3, k4, tmp = wk[0], wk[1], wk[2], wk[3], wk[4]
    for i in range(n):
        t0 = time + i * h
        if i > 0 or not k1_given:
            ref_rate(t0, sd, p, rc, sched, t0, k1)
        for j in range(10):
            tmp[j] = sd[j] + h2 * k1[j]
        ref_rate(t0 + h2, tmp, p, rc, sched, t0, k2)
        for j in range(10):
            tmp[j] = sd[j] + h2 * k2[j]
        ref_rate(t0 + h2, tmp, p, rc, sched, t0, k3)
        for j in range(10):
            tmp[j] = sd[j] + h * k3[j]
        ref_rate(t0 + h, tmp, p, rc, sched, t0, k4)
        _rk4_combine(sd, h, k1, k2, k3, k4)
    return time + dt


@njit(cache=True)
def thruster_update(forces, command, rate_limit, lag_gain, h):
    """The acting forces one sub-step ``h`` [s] later, in place: the lag (``lag_gain = 1 - exp(-h /
    T)``, 1 for none) towards the held command, then at most ``rate * h`` of change (``rate`` 0: no
    limit). The same arithmetic, in the same order, as ``thruster_update`` in ``plant_fmu/model.c``."""
    for j in range(3):
        forces[j] = follow(forces[j], command[j], lag_gain, rate_limit[j], h)


@njit(cache=True)
def follow(f, cmd, lag_gain, rate, h):
    """An actuator's output ``f`` one sub-step ``h`` [s] later: the first-order lag towards the held
    command ``cmd`` (``lag_gain``, 1: none), then at most ``rate * h`` of change (``rate`` 0: no limit)."""
    nxt = cmd if lag_gain == 1.0 else f + lag_gain * (cmd - f)
    if rate > 0.0:
        step = rate * h
        if nxt > f + step:
            nxt = f + step
        if nxt < f - step:
            nxt = f - step
    return nxt


@njit(cache=True)
def plant_step_thrusters(s, forces, command, rate_limit, lag_gain, p, cn, ce, cd, dt, n, wk):
    """:func:`plant_step` with thruster dynamics: before each sub-step the acting ``forces`` follow
    the ``command`` (:func:`thruster_update`) and are held over it."""
    h = dt / n
    for _ in range(n):
        thruster_update(forces, command, rate_limit, lag_gain, h)
        plant_step(s, forces[0], forces[1], forces[2], p, cn, ce, cd, h, 1, wk)


# --- the true plant's actuators (autopilot/core/plant_actuators.py): fins, propeller limit, buoyancy ---


@njit(cache=True)
def lift_curve(alpha, a0, m, cn):
    """The normalised lift ``s(alpha)`` [rad] for the stall angle ``a0`` [rad]: ``alpha`` below
    it, blended (Beard & McLain 2012, eq. 4.10, sharpness ``m`` [1/rad]) into the flat plate's
    normal-force lift ``cn sin(alpha) cos(alpha)`` beyond it (``cn = C_N90 / C_La`` [rad])."""
    e1 = exp(-m * (alpha - a0))
    e2 = exp(m * (alpha + a0))
    sigma = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))
    return (1.0 - sigma) * alpha + sigma * cn * sin(alpha) * cos(alpha)


@njit(cache=True)
def fin_moments(s, angles, fins, a):
    """``(M, N)`` [N m] of the fins at deflections ``angles`` [rad] in state ``s`` (speed-squared
    lift; with stall, the increment of the lift curve at the fin's flow angle)."""
    u, v, w, q, r = s[5], s[6], s[7], s[8], s[9]
    uu = u * abs(u)
    mq = 0.0
    nr = 0.0
    for k in range(fins.shape[0]):
        x, ly, lz = fins[k, F_X], fins[k, F_LY], fins[k, F_LZ]
        d = angles[k]
        if a[A_STALL] > 0.0:
            alpha = atan2(-(ly * (v + x * r) + lz * (w - x * q)), abs(u))
            a0, m, cn = a[A_STALL], a[A_SHARP], a[A_CN90] / fins[k, F_SLOPE]
            d = lift_curve(d + alpha, a0, m, cn) - lift_curve(alpha, a0, m, cn)
        lift = fins[k, F_LIFT] * uu * d
        mq = mq - x * lz * lift
        nr = nr + x * ly * lift
    return mq, nr


@njit(cache=True)
def plant_rate_actuated(s, tu, tq, tr, angles, fins, a, p, cn, ce, cd, out):
    """:func:`plant_rate` with the fins' moments and the net buoyancy ``B - W`` added to the forces."""
    mq, nr = fin_moments(s, angles, fins, a)
    buoy = a[A_BUOY]
    plant_rate(s, tu + buoy * sin(s[3]), tq + mq, tr + nr, p, cn, ce, cd, out)
    out[7] = out[7] - buoy * cos(s[3]) / p[M33]


@njit(cache=True)
def servo_update(angles, command, fins, a, lag_gain, h):
    """The fins' deflections one sub-step ``h`` [s] later, in place: the command clipped to each
    fin's travel, the servo's lag (``lag_gain = 1 - exp(-h / T)``, 1 for none), then at most
    ``rate * h`` of change (rate 0: none)."""
    rate = a[A_SERVO_RATE]
    for k in range(angles.shape[0]):
        lim = fins[k, F_MAX]
        angles[k] = follow(angles[k], min(max(command[k], -lim), lim), lag_gain, rate, h)


@njit(cache=True)
def plant_step_actuated(s, forces, command, rate_limit, lag_gain, angles, fin_cmd, fins, a, servo_gain, p,
                        cn, ce, cd, dt, n, wk):
    """The plant over ``dt`` [s] with the true actuators: per sub-step the thrusters' forces follow
    the command (surge clipped to the propeller's limit; :func:`thruster_update`) and the fins
    their servos (:func:`servo_update`), held over the sub-step; the fins' lift and the buoyancy in
    the right-hand side (:func:`plant_rate_actuated`), integrated by RK4."""
    h = dt / n
    lim = a[A_THRUST_MAX]
    if lim > 0.0:
        command[0] = min(max(command[0], -lim), lim)
    for _ in range(n):
        thruster_update(forces, command, rate_limit, lag_gain, h)
        servo_update(angles, fin_cmd, fins, a, servo_gain, h)
        _rk4_substep(s, forces[0], forces[1], forces[2], True, angles, fins, a, p, cn, ce, cd, h, wk)
