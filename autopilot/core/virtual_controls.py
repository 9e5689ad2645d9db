"""Error coordinates, transformation and virtual controls (spec C.1, C.3, C.4, D.1): the Python face.

The equations are compiled once, in :mod:`autopilot.core.law.kinematics`; this module gives them
the named types the rest of the code and the tests use (:class:`ErrorTerms`,
:class:`VirtualControlGains`).

Argument convention (SI): vehicle pose ``x y z th ps`` and the unactuated velocities ``v w``;
reference ``xd yd zd thd psd ud vd wd qd rd``; ``pse`` is the heading error, wrapped by the caller
once at the operating point, so that finite differences never straddle the +-pi cut.
"""

from __future__ import annotations

from typing import NamedTuple

from .law import kinematics
from .law.kinematics import body_to_ned_rates
from .law.numerics import wrap_angle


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
    e = kinematics.virtual_controls(x, y, z, th, ps, v, w, xd, yd, zd, thd, psd, ud, vd, wd, qd, rd, pse, *g)
    return error_terms(e, pse) if full else e[:3]


def error_terms(e: tuple, pse: float) -> ErrorTerms:
    """The :class:`ErrorTerms` of one flat tuple of the compiled virtual controls (``VC_FIELDS``)."""
    return ErrorTerms(e[3], e[4], e[5], e[6], pse, *e[7:14], e[0], e[1], e[2], *e[14:18])


def virtual_controls_vw_partials(e: ErrorTerms) -> tuple[float, float, float, float]:
    """Exact ``(P_v,r, P_w,r, P_v,q, P_w,q)``: d(rde)/dv, d(rde)/dw, d(qde)/dv, d(qde)/dw [1/m]."""
    return kinematics.vw_partials(e.A1, e.C2, e.A2, e.dF1_dv, e.dF1_dw, e.dF2_dv, e.dF2_dw)


__all__ = [
    "ErrorTerms",
    "VirtualControlGains",
    "body_to_ned_rates",
    "virtual_controls",
    "virtual_controls_vw_partials",
    "wrap_angle",
]
