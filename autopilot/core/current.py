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

The equations are compiled once, in :mod:`autopilot.core.law.kinematics` (virtual controls)
and :mod:`autopilot.core.law.torque` (the estimate's update law); this module gives them names.
"""

from __future__ import annotations

from typing import NamedTuple

from .law import kinematics, torque
from .law.kinematics import KAPPA_LIMIT_FRACTION
from .virtual_controls import VirtualControlGains, error_terms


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


def virtual_controls_current(
    x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, g: VirtualControlGains,
    cur: CurrentTerms, full=False,
):
    """Virtual controls ``(ude, rde, qde)`` with the current estimate ``cur``; ``full``: :class:`ErrorTerms`."""
    e = kinematics.virtual_controls_current(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse,
                                            *g, *cur)
    return error_terms(e, pse) if full else e[:3]


def current_estimate_rate(estimate, dp, gain: float, radius: float) -> tuple[float, float, float]:
    """``Vh' = Proj(gain (p - pd) / (1 + |p - pd|^2))`` [m/s^2] for the NED position error ``dp`` [m]."""
    return torque.current_estimate_rate(*estimate, *dp, gain, radius)


def project_to_ball(value: tuple[float, float, float], radius: float) -> tuple[float, float, float]:
    """``value`` scaled back onto the ball ``|.| <= radius`` if it lies outside."""
    return torque.project_to_ball(*value, radius)


def projected_current_rate(estimate, raw_rate, radius: float) -> tuple[float, float, float]:
    """Ball projection of the rate: on the sphere, the outward radial part of ``raw_rate`` is removed."""
    return torque.projected_current_rate(*estimate, *raw_rate, radius)


__all__ = ["CurrentTerms", "KAPPA_LIMIT_FRACTION", "current_estimate_rate", "project_to_ball", "projected_current_rate",
           "virtual_controls_current"]
