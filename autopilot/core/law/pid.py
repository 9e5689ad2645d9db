"""The conventional baseline, compiled: a cascade PID heading / depth / speed autopilot (docs/pid.md).

Three chains, one per actuated axis, each a cascade of proportional loops around the nominal
model's feed-forward, with the integral on the outermost (position) error:

* surge: along-track error ``xe`` (+ its integral) -> surge speed command ``u_c`` -> ``tau_u``;
* pitch: vertical error ``ze`` (+ its integral) -> pitch command ``theta_c`` (saturated) -> pitch-rate
  command ``q_c`` -> ``tau_q``;
* yaw: cross-track error ``ye`` (+ its integral, an integral line of sight) -> heading command
  ``psi_c`` -> yaw-rate command ``r_c`` -> ``tau_r``.

The errors are those of the reference trajectory, in the reference's own axes, so the vehicle is
held at a moving point (trajectory tracking), not only on a path. The line-of-sight look-ahead is
the vehicle's surge speed over the loop gain, so each chain is, linearised, a chain of integrators
closed by proportional gains, whose closed-loop poles :mod:`autopilot.core.pid_gains` places.

Arrays: the state ``s``, reference ``sd`` and its rate ``sdd`` (10 each, the plant state's layout);
the gains row ``gp`` (``P_*`` below); the nominal parameter row ``nom`` (``law.plant`` columns);
``mem`` (``M_*``) what persists between ticks: the three integrals, this tick's errors and whether
each chain's command stage saturated (the clamping anti-windup reads both).
"""

from __future__ import annotations

from math import atan, cos, isfinite, sin, sqrt

from numba import njit

from .kinematics import error_coordinates
from .numerics import PITCH_SINGULARITY_GUARD_RAD, wrap_angle
from .plant import D11, D55, D66, GG, M11, M22, M33, M55, M66
from .torque import BAD_INPUT, BAD_TORQUE, OK, PITCH_GUARD, finite_sum

# gains-row columns: on (1: this run flies the PID), the surge chain's speed, position and integral
# gains [1/s]; the pitch chain's rate, angle, position and integral gains [1/s]; the yaw chain's;
# the pitch command limit [rad], the speed command's margin about the reference speed [m/s], the
# smallest speed the line of sight divides by [m/s]; the pitch- and yaw-rate corrections' limits
# times u^2 [m^2/s^3] (inf: none)
(P_ON, P_KU, P_KXA, P_KXI, P_KQ, P_KTH, P_KZ, P_KZI, P_KR, P_KPSI, P_KY, P_KYI, P_THETA_MAX, P_DU,
 P_U_MIN, P_QLIM, P_RLIM) = range(17)
N_PID_GAINS = 17

# mem slots: the integrals of the along-track, vertical and cross-track errors [m s] (channel order:
# surge, pitch, yaw), this tick's errors [m], and 1 where the chain's command stage saturated
M_XI, M_ERR, M_SAT = 0, 3, 6
N_PID_MEM = 9


@njit(cache=True)
def _los(error, integral, k, ki, speed):
    """``(atan(k (e + ki xi) / U), saturated)``: the line-of-sight angle [rad] of a position error
    ``e`` [m] and its integral; saturated beyond the arctangent's near-linear range (45 degrees)."""
    arg = k * (error + ki * integral) / speed
    return atan(arg), abs(arg) > 1.0


@njit(cache=True)
def _rate_command(ref_rate, correction, lim_u2, u):
    """``(ref_rate + correction, saturated)`` [rad/s], the correction limited to ``lim_u2 / u^2``: the
    turn whose steady Munk moment the actuators hold at the surge speed ``u`` (pid_gains.rate_limits)."""
    lim = lim_u2 / max(u * u, 1e-9)
    if abs(correction) <= lim:
        return ref_rate + correction, False
    return ref_rate + (lim if correction > 0.0 else -lim), True


@njit(cache=True)
def _turning_speed(q_corr, r_corr, gp):
    """The largest surge speed [m/s] at which the pitch- and yaw-rate corrections [rad/s] are within
    :func:`_rate_command`'s limits (``lim_u2 / u^2``), and at least the line of sight's least speed."""
    u2 = min(gp[P_QLIM] / max(abs(q_corr), 1e-12), gp[P_RLIM] / max(abs(r_corr), 1e-12))
    return max(gp[P_U_MIN], sqrt(u2))


@njit(cache=True)
def pid_eval(s, sd, sdd, gp, nom, mem, out):
    """The torques ``out[0:3]`` (tau_u [N], tau_q, tau_r [N m]) for the state ``s`` and the reference
    ``(sd, sdd)``; ``mem`` gets this tick's errors and saturation flags, its integrals are read only.
    Returns a status of :mod:`.torque` (``OK``, ``BAD_INPUT``, ``PITCH_GUARD``, ``BAD_TORQUE``)."""
    if not (finite_sum(s, 10) and finite_sum(sd, 10) and finite_sum(sdd, 10)):
        return BAD_INPUT
    th, ps, u, v, w, q, r = s[3], s[4], s[5], s[6], s[7], s[8], s[9]
    thd, psd, ud, qd, rd = sd[3], sd[4], sd[5], sd[8], sd[9]
    if abs(th) > PITCH_SINGULARITY_GUARD_RAD or abs(thd) > PITCH_SINGULARITY_GUARD_RAD:
        return PITCH_GUARD
    # the position error in the reference's axes: along track, cross track (starboard), below
    e = error_coordinates(s[0], s[1], s[2], thd, psd, sd[0], sd[1], sd[2], thd)
    xe, ye, ze = e[5], e[6], e[7]
    speed = max(u, gp[P_U_MIN])
    # surge: the along-track position loop commands the speed, within the margin about ud
    du = -gp[P_KXA] * (xe + gp[P_KXI] * mem[M_XI])
    u_c = min(max(du, -gp[P_DU]), gp[P_DU]) + ud
    sat_u = abs(du) > gp[P_DU]
    # pitch: depth -> pitch command (line of sight, saturated) -> pitch-rate command
    a, sat_q = _los(ze, mem[M_XI + 1], gp[P_KZ], gp[P_KZI], speed)
    th_c = thd + a
    lim = gp[P_THETA_MAX]
    if abs(th_c) > lim:
        th_c = lim if th_c > 0.0 else -lim
        sat_q = True
    q_corr = gp[P_KTH] * (th_c - th)
    q_c, sat = _rate_command(qd, q_corr, gp[P_QLIM], u)
    sat_q = sat_q or sat
    # yaw: cross track -> heading command (integral line of sight) -> yaw-rate command
    b, sat_r = _los(ye, mem[M_XI + 2], gp[P_KY], gp[P_KYI], speed)
    heading_error = wrap_angle(psd - b - ps)
    r_corr = gp[P_KPSI] * heading_error
    r_c, sat = _rate_command(rd, r_corr, gp[P_RLIM], u)
    sat_r = sat_r or sat
    # turn first: the speed command shrinks with the cosine of the heading error (none beyond 90 deg),
    # and stays below the speed at which the turns asked for are within the rate limits
    u_c = min(u_c * max(0.0, cos(heading_error)), _turning_speed(q_corr, r_corr, gp))
    # the rate loops demand an acceleration (the reference's plus a proportional correction); the
    # nominal model turns it into a force: its inertia, its damping and restoring moment at the
    # measured state, its Coriolis and Munk terms (what the cross-coupled hull adds) fed forward
    m11, m22, m33 = nom[M11], nom[M22], nom[M33]
    tau_u = nom[M11] * (sdd[5] + gp[P_KU] * (u_c - u)) + nom[D11] * u - (m22 * v * r - m33 * w * q)
    tau_q = (nom[M55] * (sdd[8] + gp[P_KQ] * (q_c - q)) + nom[D55] * q + nom[GG] * sin(th)
             - (m33 - m11) * u * w)
    tau_r = nom[M66] * (sdd[9] + gp[P_KR] * (r_c - r)) + nom[D66] * r - (m11 - m22) * u * v
    mem[M_ERR], mem[M_ERR + 1], mem[M_ERR + 2] = xe, ze, ye
    mem[M_SAT] = 1.0 if sat_u else 0.0
    mem[M_SAT + 1] = 1.0 if sat_q else 0.0
    mem[M_SAT + 2] = 1.0 if sat_r else 0.0
    out[0], out[1], out[2], out[3] = tau_u, tau_q, tau_r, 0.0
    if not (isfinite(tau_u) and isfinite(tau_q) and isfinite(tau_r)):
        return BAD_TORQUE
    return OK


@njit(cache=True)
def pid_begin(meas, sd, sdd, gp, nom, mem, s, out):
    """The first half of a tick, as :func:`.step.controller_begin` for the adaptive law: ``s`` = the
    state the law sees (the measurement itself: the baseline has no pre-filter), the torques in
    ``out[0:3]``, ``out[3]`` = 0 (no steering priority). Returns :func:`pid_eval`'s status."""
    for j in range(10):
        s[j] = meas[j]
    return pid_eval(s, sd, sdd, gp, nom, mem, out)


@njit(cache=True)
def pid_finish(frozen, dt, mem):
    """The second half (``dt > 0``): integrate each chain's position error, except (clamping
    anti-windup) where its command stage saturated or the allocation could not reproduce its
    axis' demand (``frozen``). Returns True where some integral was held."""
    held = False
    for ch in range(3):
        if mem[M_SAT + ch] != 0.0 or frozen[ch] != 0.0:
            held = True
            continue
        mem[M_XI + ch] = mem[M_XI + ch] + dt * mem[M_ERR + ch]
    return held
