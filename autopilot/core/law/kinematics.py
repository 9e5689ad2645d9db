"""Error coordinates, transformation and virtual controls (spec C.1, C.3, C.4, D.1), compiled.

Argument convention (SI): vehicle pose ``x y z th ps`` and the unactuated velocities ``v w``;
reference ``xd yd zd thd psd ud vd wd qd rd``; ``pse`` is the heading error, wrapped by the caller
once at the operating point, so that finite differences never straddle the +-pi cut; gains
``d0`` [m/s], ``d1, d2`` in (0, 1), ``c1, c2`` [1/s].

Both virtual-control functions return one flat tuple, :data:`VC_FIELDS` in order.
"""

from __future__ import annotations

from math import asin, cos, sin, sqrt

from numba import njit

from .numerics import py_pow

#: the flat tuple of :func:`virtual_controls` / :func:`virtual_controls_current`
VC_FIELDS = ("ude", "rde", "qde", "xe", "ye", "ze", "the", "z1", "z2", "A1", "B1", "A2", "B2", "C2",
             "dF1_dv", "dF1_dw", "dF2_dv", "dF2_dw")

#: kappa saturates at this fraction of the arcsine's remaining room (1 - d); keeps |s| <= 0.95.
KAPPA_LIMIT_FRACTION = 0.95


@njit(cache=True)
def error_coordinates(x, y, z, th, ps, xd, yd, zd, thd):
    """C.1: the position error in the vehicle's body frame ``e = R(theta, psi)^T (p - pd)`` and its
    norm: ``(cth, sth, cps, sps, tth, xe, ye, ze, the, ye2, ze2, Wsq, W)``."""
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    tth = sth / cth
    dx, dy, dz = x - xd, y - yd, z - zd
    xe = cps * cth * dx + sps * cth * dy - sth * dz
    ye = -sps * dx + cps * dy
    ze = sth * cps * dx + sth * sps * dy + cth * dz
    the = th - thd
    xe2, ye2, ze2 = xe * xe, ye * ye, ze * ze
    Wsq = 1.0 + xe2 + ye2 + ze2
    return cth, sth, cps, sps, tth, xe, ye, ze, the, ye2, ze2, Wsq, sqrt(Wsq)


@njit(cache=True)
def reference_velocity_body(cth, sth, thd, pse, ud, vd, wd):
    """``c = R^T Rd nu1d`` with ``R^T Rd = Ry(th)^T Rz(-pse) Ry(thd)``: the reference velocity in
    body axes, and ``a0``, the reference's speed in its horizontal plane: ``(c_x, c_y, c_z, a0)``."""
    cthd, sthd = cos(thd), sin(thd)
    cpe, spe = cos(pse), sin(pse)
    a0, a2 = cthd * ud + sthd * wd, -sthd * ud + cthd * wd
    b0, b1 = cpe * a0 + spe * vd, -spe * a0 + cpe * vd
    return cth * b0 - sth * a2, b1, sth * b0 + cth * a2, a0


@njit(cache=True)
def rate_virtual_controls(ude, z1, z2, A1, B1, A2, B2, C2, F1, F2, c1, c2, k1, k2, xe, ye, ze, the, ye2, ze2, Wsq):
    """D.1's yaw- and pitch-rate virtual controls from the transformed errors ``z1, z2``, their
    coefficients and drifts, and the flat tuple :data:`VC_FIELDS` (``k1 = d1 / W1``, ``k2 = d2 / W2``:
    the drifts' slopes, whose v/w partials close the tuple)."""
    rde = (-c1 * z1 - B1 * ude - F1) / A1
    qde = (-c2 * z2 - C2 * rde - B2 * ude - F2) / A2
    yz = ye * ze / Wsq
    return (ude, rde, qde, xe, ye, ze, the, z1, z2, A1, B1, A2, B2, C2,
            k1 * (1.0 - ye2 / Wsq), -k1 * yz, k2 * yz, -k2 * (1.0 - ze2 / Wsq))


@njit(cache=True)
def virtual_controls(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, d0, d1, d2, c1, c2):
    """Spec C.3, C.4, D.1: the virtual controls ``ude`` [m/s], ``rde``, ``qde`` [rad/s] and the
    terms they come from (:data:`VC_FIELDS`)."""
    cth, sth, cps, sps, tth, xe, ye, ze, the, ye2, ze2, Wsq, W = error_coordinates(x, y, z, th, ps, xd, yd, zd, thd)
    cthd, sthd = cos(thd), sin(thd)
    # C.3: transformation.
    W1 = sqrt(Wsq - d1 * d1 * ye2)
    W2 = sqrt(Wsq - d2 * d2 * ze2)
    z1 = pse + asin(d1 * ye / W)
    z2 = the - asin(d2 * ze / W)
    # C.4: coefficients of the z-dynamics.
    A1 = (1.0 - d1 * (cth * xe + sth * ze) / W1) / cth
    B1 = -d1 * xe * ye / (W1 * Wsq)
    A2 = 1.0 - d2 * xe / W2
    C2 = -d2 * tth * ye / W2
    B2 = d2 * xe * ze / (W2 * Wsq)
    c_x, c_y, c_z, _ = reference_velocity_body(cth, sth, thd, pse, ud, vd, wd)
    # Drift terms F1, F2: z1', z2' evaluated at u = ud, q = qd, r = rd.
    ex0 = ud - c_x + rd * ye - qd * ze
    ey0 = v - c_y - rd * (xe + tth * ze)
    ez0 = w - c_z + tth * rd * ye + qd * xe
    Wdot0_over_W = (xe * ex0 + ye * ey0 + ze * ez0) / Wsq
    k1, k2 = d1 / W1, d2 / W2
    F1 = rd * (1.0 / cth - 1.0 / cthd) + k1 * (ey0 - ye * Wdot0_over_W)
    F2 = -k2 * (ez0 - ze * Wdot0_over_W)
    # D.1: virtual controls.
    W1mW = W1 - W
    ude = (
        -d0 * xe
        + ((W2 - W) + cth * cthd * W1mW) * ud
        - cth * d1 * vd * ye
        - (d2 * ze - cth * sthd * W1mW) * wd
    ) / W
    return rate_virtual_controls(ude, z1, z2, A1, B1, A2, B2, C2, F1, F2, c1, c2, k1, k2, xe, ye, ze, the, ye2, ze2, Wsq)


@njit(cache=True)
def smooth_saturation(x, lim):
    """``(S(x), S'(x))`` of ``S(x) = x / (1 + (x / lim)^4)^(1/4)``: monotone, bounded by ``lim``,
    within 0.2 % of the identity up to ``|x| = lim / 2`` (a ``tanh`` would bias the current estimate
    by a few percent to make up for its own droop)."""
    a = 1.0 + py_pow(x / lim, 4.0)
    return x / py_pow(a, 0.25), py_pow(a, -1.25)


@njit(cache=True)
def virtual_controls_current(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse,
                             d0, d1, d2, c1, c2, cn, ce, cd, dcn, dce, dcd, dthd, dud, dwd):
    """The virtual controls with an estimate ``(cn, ce, cd)`` [m/s] of the NED current
    (docs/controller-current.md): ``(dcn, dce, dcd)`` its adaptation rate [m/s^2], ``dthd`` the
    reference pitch rate, ``dud, dwd`` the reference accelerations. With a zero estimate every
    formula reduces to spec C.4 / D.1. Returns :data:`VC_FIELDS`."""
    cth, sth, cps, sps, tth, xe, ye, ze, the, ye2, ze2, Wsq, W = error_coordinates(x, y, z, th, ps, xd, yd, zd, thd)
    cthd, sthd = cos(thd), sin(thd)
    # b = R^T Vh, the estimated current in body axes; hx is its horizontal part along the heading.
    hx = cps * cn + sps * ce
    bx = cth * hx - sth * cd
    by = -sps * cn + cps * ce
    bz = sth * hx + cth * cd
    # Rates of b through the adaptation law alone (pose rates enter through psi', theta' below).
    by_v = -sps * dcn + cps * dce
    bz_v = sth * (cps * dcn + sps * dce) + cth * dcd
    # Crab terms: kappa1 cancels bh_y through the heading, kappa2 bh_z through the pitch.
    a0 = cthd * ud + sthd * wd
    a0_dot = (-sthd * ud + cthd * wd) * dthd + cthd * dud + sthd * dwd
    k1, k1p = smooth_saturation(by / a0, KAPPA_LIMIT_FRACTION * (1.0 - d1))
    k2, k2p = smooth_saturation(bz / ud, KAPPA_LIMIT_FRACTION * (1.0 - d2))
    s1 = d1 * ye / W + k1
    s2 = d2 * ze / W + k2
    W1 = W * sqrt(1.0 - s1 * s1)  # W cos(sigma1); spec's varpi_1 when kappa1 = 0
    W2 = W * sqrt(1.0 - s2 * s2)
    z1 = pse + asin(s1)
    z2 = the - asin(s2)
    # z-dynamics coefficients: r enters kappa1 through psi' = r / cos(theta); q and r enter kappa2.
    A1 = 1.0 / cth - (d1 * (xe + tth * ze) + k1p * hx * W / (a0 * cth)) / W1
    B1 = -d1 * xe * ye / (W1 * Wsq)
    A2 = 1.0 - (d2 * xe + k2p * bx * W / ud) / W2
    C2 = -tth * (d2 * ye + k2p * by * W / ud) / W2
    B2 = d2 * xe * ze / (W2 * Wsq)
    c_x, c_y, c_z, _ = reference_velocity_body(cth, sth, thd, pse, ud, vd, wd)
    # Drift at u = ud, q = qd, r = rd, with the estimated current in the kinematics.
    ex0 = ud - c_x + rd * ye - qd * ze + bx
    ey0 = v - c_y - rd * (xe + tth * ze) + by
    ez0 = w - c_z + tth * rd * ye + qd * xe + bz
    Wdot0_over_W = (xe * ex0 + ye * ey0 + ze * ez0) / Wsq
    kap1_dot0 = k1p * ((by_v - hx * rd / cth) / a0 - by * a0_dot / (a0 * a0))
    kap2_dot0 = k2p * ((bx * qd + tth * by * rd + bz_v) / ud - bz * dud / (ud * ud))
    kw1, kw2 = d1 / W1, d2 / W2
    F1 = rd * (1.0 / cth - 1.0 / cthd) + kw1 * (ey0 - ye * Wdot0_over_W) + W * kap1_dot0 / W1
    F2 = -kw2 * (ez0 - ze * Wdot0_over_W) - W * kap2_dot0 / W2
    W1mW = W1 - W
    ude = (
        -d0 * xe
        + ((W2 - W) + cth * cthd * W1mW) * ud
        - cth * W * s1 * vd
        - (W * s2 - cth * sthd * W1mW) * wd
    ) / W - bx
    return rate_virtual_controls(ude, z1, z2, A1, B1, A2, B2, C2, F1, F2, c1, c2, kw1, kw2, xe, ye, ze, the, ye2, ze2,
                                 Wsq)


@njit(cache=True)
def vw_partials(A1, C2, A2, dF1_dv, dF1_dw, dF2_dv, dF2_dw):
    """Exact ``(P_v,r, P_w,r, P_v,q, P_w,q)`` [1/m]: the virtual controls are linear in v and w (only
    F1 and F2 depend on them), so the partials are closed-form; ``ude`` depends on neither."""
    pvr = -dF1_dv / A1
    pwr = -dF1_dw / A1
    pvq = (-C2 * pvr - dF2_dv) / A2
    pwq = (-C2 * pwr - dF2_dw) / A2
    return pvr, pwr, pvq, pwq


@njit(cache=True)
def body_to_ned_rates(th, ps, u, v, w, q, r):
    """Pose rates ``(x', y', z', theta', psi')`` from body velocities (kinematics of spec A, no current)."""
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    return (cps * cth * u - sps * v + sth * cps * w, sps * cth * u + cps * v + sth * sps * w, -sth * u + cth * w,
            q, r / cth)
