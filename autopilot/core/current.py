"""Virtual controls with an ocean-current estimate (docs/controller-current.md).

The plant's kinematics carry the NED water velocity ``V_c``: ``eta1' = R nu_r + V_c`` with
``nu_r = (u, v, w)`` the velocity through the water (the state the kinetics use). In the vehicle's
body frame the current adds ``b = R^T V_c`` to the error kinematics: ``e' = (nominal) + b``.

With an estimate ``Vh`` of ``V_c`` the virtual controls of spec D.1 are re-derived so that, on the
set z1 = z2 = 0, the estimated current is cancelled in all three axes:

* along track, ``ude`` asks for ``-bh_x`` more surge speed through the water;
* across track and vertically the transformation (7) gets a crab term ``kappa``:
  ``z1 = pse + asin(d1 ye / W + kappa1)``, ``z2 = the - asin(d2 ze / W + kappa2)`` with
  ``kappa1 = S(bh_y / a0)``, ``kappa2 = S(bh_z / ud)``, ``a0 = cos(thd) ud + sin(thd) wd`` (the
  reference's speed in its horizontal plane) and ``S(x) = x / (1 + (x / L)^4)^(1/4)`` a smooth
  saturation that keeps the arcsine defined (``L = KAPPA_LIMIT_FRACTION * (1 - d)``).

The drift terms F1, F2 and the coefficients A1, B1, A2, B2, C2 follow from differentiating these
definitions along the plant with the estimated current (checked against sympy in
tests/test_core_current.py). ``kappa`` depends on the heading (and pitch), so A1, A2 and C2 gain a
term; the triangular structure (z1 has no q) is kept because ``bh_y`` does not depend on pitch.
With ``Vh = 0`` every formula reduces to spec C.4 / D.1.

Pure: plain floats, no I/O.
"""

from __future__ import annotations

from math import asin, cos, sin, sqrt
from typing import NamedTuple

from .virtual_controls import ErrorTerms, VirtualControlGains

#: kappa saturates at this fraction of the arcsine's remaining room (1 - d); keeps |s| <= 0.95.
KAPPA_LIMIT_FRACTION = 0.95


class CurrentTerms(NamedTuple):
    """The current estimate and every rate its crab terms need (SI units)."""

    cn: float  #: estimated current, north [m/s]
    ce: float  #: east [m/s]
    cd: float  #: down [m/s]
    dcn: float  #: rate of the estimate (the adaptation law) [m/s^2]
    dce: float
    dcd: float
    dthd: float  #: reference pitch rate thd' [rad/s]
    dud: float  #: reference surge acceleration ud' [m/s^2]
    dwd: float  #: reference heave acceleration wd' [m/s^2]

    def shifted(self, k: float) -> "CurrentTerms":
        """The estimate moved by ``k`` seconds along its own rate (rates held: second order)."""
        return self._replace(cn=self.cn + k * self.dcn, ce=self.ce + k * self.dce, cd=self.cd + k * self.dcd)


def _sat(x: float, lim: float) -> tuple[float, float]:
    """``(S(x), S'(x))`` of the smooth saturation ``S(x) = x / (1 + (x / lim)^4)^(1/4)``.

    Monotone, bounded by ``lim``, and within 0.2 % of the identity up to ``|x| = lim / 2``: a
    crab term that is not needed at its limit stays what the geometry asks for (a ``tanh`` would
    bias the current estimate by a few percent to make up for its own droop).
    """
    a = 1.0 + (x / lim) ** 4
    return x / a**0.25, a**-1.25


def virtual_controls_current(
    x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, g: VirtualControlGains,
    cur: CurrentTerms, full=False,
):
    """Virtual controls ``(ude, rde, qde)`` with the current estimate ``cur``; ``full``: :class:`ErrorTerms`."""
    d1, d2 = g.d1, g.d2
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
    # b = R^T Vh, the estimated current in body axes; hx is its horizontal part along the heading.
    cn, ce, cd = cur.cn, cur.ce, cur.cd
    hx = cps * cn + sps * ce
    bx = cth * hx - sth * cd
    by = -sps * cn + cps * ce
    bz = sth * hx + cth * cd
    # Rates of b through the adaptation law alone (pose rates enter through psi', theta' below).
    by_v = -sps * cur.dcn + cps * cur.dce
    bz_v = sth * (cps * cur.dcn + sps * cur.dce) + cth * cur.dcd
    # Crab terms: kappa1 cancels bh_y through the heading, kappa2 bh_z through the pitch.
    a0 = cthd * ud + sthd * wd
    a0_dot = (-sthd * ud + cthd * wd) * cur.dthd + cthd * cur.dud + sthd * cur.dwd
    k1, k1p = _sat(by / a0, KAPPA_LIMIT_FRACTION * (1.0 - d1))
    k2, k2p = _sat(bz / ud, KAPPA_LIMIT_FRACTION * (1.0 - d2))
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
    cpe, spe = cos(pse), sin(pse)
    a2 = -sthd * ud + cthd * wd
    b0, b1 = cpe * a0 + spe * vd, -spe * a0 + cpe * vd
    c_x, c_y, c_z = cth * b0 - sth * a2, b1, sth * b0 + cth * a2
    # Drift at u = ud, q = qd, r = rd, with the estimated current in the kinematics.
    ex0 = ud - c_x + rd * ye - qd * ze + bx
    ey0 = v - c_y - rd * (xe + tth * ze) + by
    ez0 = w - c_z + tth * rd * ye + qd * xe + bz
    Wdot0_over_W = (xe * ex0 + ye * ey0 + ze * ez0) / Wsq
    kap1_dot0 = k1p * ((by_v - hx * rd / cth) / a0 - by * a0_dot / (a0 * a0))
    kap2_dot0 = k2p * ((bx * qd + tth * by * rd + bz_v) / ud - bz * cur.dud / (ud * ud))
    kw1, kw2 = d1 / W1, d2 / W2
    F1 = rd * (1.0 / cth - 1.0 / cthd) + kw1 * (ey0 - ye * Wdot0_over_W) + W * kap1_dot0 / W1
    F2 = -kw2 * (ez0 - ze * Wdot0_over_W) - W * kap2_dot0 / W2
    W1mW = W1 - W
    ude = (
        -g.d0 * xe
        + ((W2 - W) + cth * cthd * W1mW) * ud
        - cth * W * s1 * vd
        - (W * s2 - cth * sthd * W1mW) * wd
    ) / W - bx
    rde = (-g.c1 * z1 - B1 * ude - F1) / A1
    qde = (-g.c2 * z2 - C2 * rde - B2 * ude - F2) / A2
    if not full:
        return ude, rde, qde
    yz = ye * ze / Wsq
    return ErrorTerms(
        xe, ye, ze, the, pse, z1, z2, A1, B1, A2, B2, C2, ude, rde, qde,
        kw1 * (1.0 - ye2 / Wsq), -kw1 * yz, kw2 * yz, -kw2 * (1.0 - ze2 / Wsq),
    )


def current_estimate_rate(estimate, dp, gain: float, radius: float) -> tuple[float, float, float]:
    """``Vh' = Proj(gain (p - pd) / (1 + |p - pd|^2))`` [m/s^2] for the NED position error ``dp`` [m]."""
    dx, dy, dz = dp
    k = gain / (1.0 + dx * dx + dy * dy + dz * dz)
    return projected_current_rate(estimate, (k * dx, k * dy, k * dz), radius)


def project_to_ball(value: tuple[float, float, float], radius: float) -> tuple[float, float, float]:
    """``value`` scaled back onto the ball ``|.| <= radius`` if it lies outside."""
    n2 = value[0] * value[0] + value[1] * value[1] + value[2] * value[2]
    if n2 <= radius * radius:
        return value
    k = radius / sqrt(n2)
    return (value[0] * k, value[1] * k, value[2] * k)


def projected_current_rate(estimate, raw_rate, radius: float) -> tuple[float, float, float]:
    """Ball projection of the rate: on the sphere, the outward radial part of ``raw_rate`` is removed."""
    n2 = estimate[0] ** 2 + estimate[1] ** 2 + estimate[2] ** 2
    dot = estimate[0] * raw_rate[0] + estimate[1] * raw_rate[1] + estimate[2] * raw_rate[2]
    if n2 >= radius * radius and dot > 0.0:
        k = dot / n2
        return tuple(r - k * c for r, c in zip(raw_rate, estimate))  # type: ignore[return-value]
    return tuple(raw_rate)  # type: ignore[return-value]


__all__ = ["CurrentTerms", "KAPPA_LIMIT_FRACTION", "current_estimate_rate", "project_to_ball", "projected_current_rate",
           "virtual_controls_current"]
