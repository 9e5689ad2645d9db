"""The baseline PID's gains from its bandwidths: pole placement on each axis' chain (docs/pid.md).

Linearised about straight flight at surge speed ``U``, with the nominal model fed forward (the law
in :mod:`autopilot.core.law.pid` demands accelerations and turns them into forces with the nominal
inertias, damping, restoring moment and Munk terms), each axis is a chain of integrators::

    surge:  xi' = xe,  xe' = u~,  u~' = k_u (u~_c - u~)                           (3 poles)
    yaw:    xi' = ye,  ye' = U psi~,  psi~' = r~,  r~' = k_r (r~_c - r~)          (4 poles)
    pitch:  the same with ze, -theta~, -q~                                          (4 poles)

closed by one proportional gain per loop (each loop commands the next inner one). For such a
cascade the characteristic polynomial is ``s^n + k_n s^(n-1) + k_n k_(n-1) s^(n-2) + ...``, so the
gains placing the poles ``-p_1 .. -p_n`` are ratios of the poles' elementary symmetric sums
``e_j``: innermost ``e_1``, then ``e_2 / e_1``, ``e_3 / e_2``, ... The rule places the innermost pole at
the axis' bandwidth and each loop around it ``loop_ratio`` times slower. The gains are
accelerations per error, the same for every vehicle; the nominal model turns them into forces
(``K = m_ii k - d_ii`` on the rate error), which is how the rule fits any vehicle file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from math import isfinite
from typing import Any, Mapping

import numpy as np

from .controller import settings_from_dict
from .law import pid as law
from .law.numerics import PITCH_SINGULARITY_GUARD_RAD
from .params import ConfigError


@dataclass(frozen=True)
class PidSettings:
    """The baseline's design choices (docs/pid.md, "Tuning"); SI units in the names."""

    surge_bandwidth_radps: float = 1.0  #: the speed loop's pole [1/s]
    pitch_bandwidth_radps: float = 2.0  #: the pitch-rate loop's pole [1/s]
    yaw_bandwidth_radps: float = 2.0  #: the yaw-rate loop's pole [1/s]
    loop_ratio: float = 3.0  #: each outer loop's pole this many times slower than the one inside it, > 1
    pitch_max_rad: float = 0.6  #: the pitch command's limit [rad], below the singularity guard
    speed_margin_mps: float = 2.0  #: the speed command stays within this of the reference's speed [m/s]
    los_min_speed_mps: float = 0.5  #: the line of sight's look-ahead uses at least this speed [m/s]
    #: share of the pitch / yaw capacity the steady Munk moment of a commanded turn may take, in (0, 1]
    munk_share: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not isfinite(v) or v <= 0.0:
                raise ConfigError(f"{f.name}: expected a finite number > 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.loop_ratio <= 1.0:
            raise ConfigError(f"loop_ratio: must be > 1 (outer loops slower), got {self.loop_ratio!r}")
        if self.munk_share > 1.0:
            raise ConfigError(f"munk_share: must be in (0, 1], got {self.munk_share!r}")
        if self.pitch_max_rad >= PITCH_SINGULARITY_GUARD_RAD:
            raise ConfigError(f"pitch_max_rad: must be below the pitch guard {PITCH_SINGULARITY_GUARD_RAD} rad, "
                              f"got {self.pitch_max_rad!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "pid") -> "PidSettings":
        """Build from a mapping; missing keys take the defaults, unknown keys are refused."""
        return settings_from_dict(cls, data, where, "setting")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def chain_poles(bandwidth: float, ratio: float, n: int) -> tuple[float, ...]:
    """The ``n`` closed-loop poles' magnitudes [1/s] of a chain, innermost first: ``w, w/N, w/N^2 ...``."""
    return tuple(bandwidth / ratio ** j for j in range(n))


def chain_gains(poles) -> tuple[float, ...]:
    """The cascade's proportional gains [1/s], innermost first, that place the chain's poles at
    ``-p`` for ``p`` in ``poles``: ``e_1, e_2 / e_1, ..., e_n / e_(n-1)``."""
    e = np.poly([-p for p in poles])  # 1, e_1, ..., e_n: the coefficients of prod(s + p)
    return tuple(float(e[j + 1] / e[j]) for j in range(len(poles)))


def rate_limits(settings: PidSettings, nominal, capacity) -> tuple[float, float]:
    """The pitch- and yaw-rate corrections' limits times ``u^2`` [m^2/s^3]: in a steady turn at rate
    ``r`` the hull sideslips at ``v = -m11 u r / d22`` and its Munk moment ``(m11 - m22) u v`` grows with
    ``u^2 r``; the limit keeps it within ``munk_share`` of the yaw capacity (pitch: heave, d33, m33).
    ``capacity`` (tau_u, tau_q, tau_r) [N, N m] of the actuators; None: no limits (inf)."""
    if capacity is None:
        return float("inf"), float("inf")
    p, share = nominal, settings.munk_share
    q = share * capacity[1] * p.d33 / max(abs(p.m33 - p.m11) * p.m11, 1e-12)
    r = share * capacity[2] * p.d22 / max(abs(p.m11 - p.m22) * p.m11, 1e-12)
    return q, r


def pid_gains_row(settings: PidSettings | None = None, nominal=None, capacity=None) -> np.ndarray:
    """The compiled law's gains row (``law.pid.P_*`` columns); ``nominal`` (VehicleParams) and the
    actuators' ``capacity`` set the rate limits (:func:`rate_limits`; either None: none)."""
    s = settings or PidSettings()
    ku, kxa, kxi = chain_gains(chain_poles(s.surge_bandwidth_radps, s.loop_ratio, 3))
    kq, kth, kz, kzi = chain_gains(chain_poles(s.pitch_bandwidth_radps, s.loop_ratio, 4))
    kr, kpsi, ky, kyi = chain_gains(chain_poles(s.yaw_bandwidth_radps, s.loop_ratio, 4))
    row = np.zeros(law.N_PID_GAINS)
    row[law.P_ON] = 1.0
    row[[law.P_KU, law.P_KXA, law.P_KXI]] = ku, kxa, kxi
    row[[law.P_KQ, law.P_KTH, law.P_KZ, law.P_KZI]] = kq, kth, kz, kzi
    row[[law.P_KR, law.P_KPSI, law.P_KY, law.P_KYI]] = kr, kpsi, ky, kyi
    row[law.P_THETA_MAX], row[law.P_DU], row[law.P_U_MIN] = s.pitch_max_rad, s.speed_margin_mps, s.los_min_speed_mps
    row[law.P_QLIM], row[law.P_RLIM] = rate_limits(s, nominal, capacity) if nominal is not None else (np.inf,) * 2
    return row


def torque_gains(settings: PidSettings, nominal) -> dict[str, float]:
    """The rule in the classical form, for the docs and the operator: per axis the force per unit
    rate error ``m k - d`` (what the rate loop adds to the damping the hull already has) and the
    force per unit angle / speed error, from the nominal model ``nominal`` (VehicleParams)."""
    row = pid_gains_row(settings)
    return {
        "surge_N_per_mps": nominal.m11 * row[law.P_KU] - nominal.d11,
        "pitch_Nm_per_radps": nominal.m55 * row[law.P_KQ] - nominal.d55,
        "pitch_Nm_per_rad": nominal.m55 * row[law.P_KQ] * row[law.P_KTH],
        "yaw_Nm_per_radps": nominal.m66 * row[law.P_KR] - nominal.d66,
        "yaw_Nm_per_rad": nominal.m66 * row[law.P_KR] * row[law.P_KPSI],
    }
