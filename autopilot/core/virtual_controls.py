"""Error coordinates, transformation and virtual controls (spec C.1, C.3, C.4, D.1).

Everything here is a pure function of plain floats: it is evaluated three times per controller step
(centre and +-h along the known vector field, spec E), so it is written flat for speed.

Argument convention (SI): vehicle pose ``x y z th ps`` and the unactuated velocities ``v w``;
reference ``xd yd zd thd psd ud vd wd qd rd``; ``pse`` is the heading error, wrapped by the caller
once at the operating point, so that finite differences never straddle the +-pi cut.
"""

from __future__ import annotations

from math import asin, cos, pi, remainder, sin, sqrt
from typing import NamedTuple


def wrap_angle(a: float) -> float:
    """Wrap an angle [rad] into (-pi, pi]."""
    r = remainder(a, 2.0 * pi)
    return pi if r == -pi else r


class VirtualControlGains(NamedTuple):
    """Gains of the kinematic (outer) loop: spec D.1 / eq. (39). Dimensionless except as noted."""

    d0: float  #: surge-error gain [m/s]
    d1: float  #: yaw transformation gain, 0 < d1 < 1
    d2: float  #: pitch transformation gain, 0 < d2 < 1
    c1: float  #: z1 convergence rate [1/s]
    c2: float  #: z2 convergence rate [1/s]


class ErrorTerms(NamedTuple):
    """All quantities of one virtual-control evaluation (for the torque laws and logging)."""

    xe: float  #: body-frame along-track error [m]
    ye: float  #: body-frame cross-track error [m]
    ze: float  #: body-frame vertical error [m]
    the: float  #: pitch error [rad]
    pse: float  #: heading error [rad], wrapped
    z1: float  #: transformed yaw error [rad]
    z2: float  #: transformed pitch error [rad]
    A1: float
    B1: float
    A2: float
    B2: float
    C2: float
    ude: float  #: surge-velocity-error virtual control [m/s]
    rde: float  #: yaw-rate-error virtual control [rad/s]
    qde: float  #: pitch-rate-error virtual control [rad/s]
    dF1_dv: float  #: partial derivatives of the drift terms in v, w (F1, F2 are linear in v, w)
    dF1_dw: float
    dF2_dv: float
    dF2_dw: float


def virtual_controls(
    x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, g: VirtualControlGains, full=False
):
    """Virtual controls ``(ude, rde, qde)`` of spec D.1; with ``full=True`` an :class:`ErrorTerms`.

    ``ude`` [m/s] is the surge-velocity error the outer loop asks for, ``rde`` and ``qde`` [rad/s]
    the yaw- and pitch-rate errors; each is a smooth function of pose, v, w and the reference.
    """
    d1, d2 = g.d1, g.d2
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    cthd, sthd = cos(thd), sin(thd)
    tth = sth / cth
    dx, dy, dz = x - xd, y - yd, z - zd
    # C.1: position error in the vehicle's body frame, e = R(theta, psi)^T (p - pd).
    xe = cps * cth * dx + sps * cth * dy - sth * dz
    ye = -sps * dx + cps * dy
    ze = sth * cps * dx + sth * sps * dy + cth * dz
    the = th - thd
    # C.3: transformation.
    xe2, ye2, ze2 = xe * xe, ye * ye, ze * ze
    Wsq = 1.0 + xe2 + ye2 + ze2
    W = sqrt(Wsq)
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
    # c = R^T Rd nu1d with R^T Rd = Ry(th)^T Rz(-pse) Ry(thd): reference velocity in body axes.
    cpe, spe = cos(pse), sin(pse)
    a0, a2 = cthd * ud + sthd * wd, -sthd * ud + cthd * wd
    b0, b1 = cpe * a0 + spe * vd, -spe * a0 + cpe * vd
    c_x, c_y, c_z = cth * b0 - sth * a2, b1, sth * b0 + cth * a2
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
        -g.d0 * xe
        + ((W2 - W) + cth * cthd * W1mW) * ud
        - cth * d1 * vd * ye
        - (d2 * ze - cth * sthd * W1mW) * wd
    ) / W
    rde = (-g.c1 * z1 - B1 * ude - F1) / A1
    qde = (-g.c2 * z2 - C2 * rde - B2 * ude - F2) / A2
    if not full:
        return ude, rde, qde
    yz = ye * ze / Wsq
    return ErrorTerms(
        xe, ye, ze, the, pse, z1, z2, A1, B1, A2, B2, C2, ude, rde, qde,
        k1 * (1.0 - ye2 / Wsq), -k1 * yz, k2 * yz, -k2 * (1.0 - ze2 / Wsq),
    )


def virtual_controls_vw_partials(e: ErrorTerms) -> tuple[float, float, float, float]:
    """Exact ``(P_v,r, P_w,r, P_v,q, P_w,q)``: d(rde)/dv, d(rde)/dw, d(qde)/dv, d(qde)/dw [1/m].

    The virtual controls are linear in v and w (only F1 and F2 depend on them), so the partials are
    closed-form; ``ude`` does not depend on v or w at all.
    """
    pvr = -e.dF1_dv / e.A1
    pwr = -e.dF1_dw / e.A1
    pvq = (-e.C2 * pvr - e.dF2_dv) / e.A2
    pwq = (-e.C2 * pwr - e.dF2_dw) / e.A2
    return pvr, pwr, pvq, pwq


def body_to_ned_rates(th: float, ps: float, u: float, v: float, w: float, q: float, r: float):
    """Pose rates ``(x', y', z', theta', psi')`` from body velocities (kinematics of spec A, no current)."""
    cth, sth, cps, sps = cos(th), sin(th), cos(ps), sin(ps)
    return (
        cps * cth * u - sps * v + sth * cps * w,
        sps * cth * u + cps * v + sth * sps * w,
        -sth * u + cth * w,
        q,
        r / cth,
    )


__all__ = [
    "ErrorTerms",
    "VirtualControlGains",
    "body_to_ned_rates",
    "virtual_controls",
    "virtual_controls_vw_partials",
    "wrap_angle",
]
