"""Reference generator: the virtual vehicle of eq. (4) driven by reference torques (spec B, F, F.2).

The virtual vehicle is the 5-DOF model on the *nominal* parameters. Its torques are a known
function ``tau_d(t, sd)``, so the reference derivatives the controller needs are exact: they are the
model's right-hand side at the sample. Torque laws are small callables:

* :class:`PaperReferenceTorques`: eq. (37) (cruise 5 m/s, straight until 150 s, then a gentle curve);
* :class:`CommandedReferenceTorques`: model-cancelling law of F.2 that drives ``ud -> U``,
  ``thd -> theta_c`` and ``rd -> r_c``; the commands may be changed between steps (guidance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from .controller import ReferenceSample
from .dynamics import State, params_row, substeps
from .law import plant as law
from .params import ConfigError, VehicleParams, state_from_sequence

# The torque laws' equations are compiled once (autopilot/core/law/plant.py: ref_torques); the
# classes below hold their settings, which guidance may change between steps.


@dataclass
class PaperReferenceTorques:
    """Eq. (37) read as in spec F (A19-A21).

    ``curve_sign`` selects the reading of the post-switch term: ``-1`` gives
    ``5 sin(0.0061 t) - 5 cos(0.0061 t)`` (default), ``+1`` the alternative ``+``.
    """

    switch_time_s: float = 150.0
    cruise_speed_mps: float = 5.0
    curve_sign: float = -1.0

    def row(self) -> list[float]:
        """The settings as the compiled law reads them (``law.plant`` REF_* columns)."""
        return [0.0, self.switch_time_s, self.cruise_speed_mps, self.curve_sign] + [0.0] * 9

    def schedule(self) -> np.ndarray:
        """No depth schedule: an empty (0, 2) array."""
        return np.zeros((0, 2))

    def __call__(self, t: float, sd: Sequence[float], p: VehicleParams, t_step: float | None = None):
        """``(tau_u, tau_q, tau_r)`` at ``(t, sd)`` on the model ``p`` (branches chosen at ``t_step``)."""
        return _torques(self, t, sd, p, t_step)


@dataclass
class CommandedReferenceTorques:
    """Model-cancelling reference torques of spec F.2.

    Commands: ``speed_mps`` (U), ``pitch_rad`` (theta_c, ignored while ``depth_schedule`` is set),
    ``yaw_rate_radps`` (r_c). ``depth_schedule`` is a list of ``(t_start_s, z_cmd_m)``; while set,
    ``theta_c = -theta_max tanh(k_z (z_cmd - zd))``.
    """

    speed_mps: float = 2.0
    pitch_rad: float = 0.0
    yaw_rate_radps: float = 0.0
    depth_schedule: tuple[tuple[float, float], ...] | None = None
    k_u: float = 0.2  #: speed loop rate [1/s]
    wn: float = 0.5  #: pitch loop natural frequency [rad/s]
    zeta: float = 1.0  #: pitch loop damping ratio
    k_r: float = 0.3  #: yaw-rate loop rate [1/s]
    theta_max: float = 0.35  #: depth law pitch limit [rad]
    k_z: float = 0.05  #: depth law gain [1/m]

    def row(self) -> list[float]:
        """The settings as the compiled law reads them (``law.plant`` REF_* columns)."""
        return [1.0, 0.0, 0.0, 0.0, self.speed_mps, self.pitch_rad, self.yaw_rate_radps, self.k_u, self.wn, self.zeta,
                self.k_r, self.theta_max, self.k_z]

    def schedule(self) -> np.ndarray:
        """The depth schedule as an (m, 2) array of ``(t_start_s, z_cmd_m)`` (empty: none)."""
        if not self.depth_schedule:
            return np.zeros((0, 2))
        return np.array(self.depth_schedule, dtype=np.float64).reshape(-1, 2)

    def pitch_command(self, t: float, zd: float) -> float:
        """theta_c [rad] at schedule time ``t`` [s] and reference depth ``zd`` [m]."""
        return law.pitch_command(np.array(self.row()), self.schedule(), t, zd)

    def __call__(self, t: float, sd: Sequence[float], p: VehicleParams, t_step: float | None = None):
        """``(tau_u, tau_q, tau_r)`` at ``(t, sd)`` on the model ``p`` (branches chosen at ``t_step``)."""
        return _torques(self, t, sd, p, t_step)


TorqueLaw = Union[PaperReferenceTorques, CommandedReferenceTorques]


def _torques(torques: TorqueLaw, t: float, sd: Sequence[float], p: VehicleParams, t_step: float | None):
    return law.ref_torques(t, np.array(sd, dtype=np.float64), params_row(p), np.array(torques.row()),
                           torques.schedule(), t if t_step is None else t_step)


class VirtualVehicle:
    """The reference trajectory: nominal model + reference torques, RK4 with sub-steps of ``max_step`` [s]."""

    def __init__(self, nominal: VehicleParams, sd0: Sequence[float], torques: TorqueLaw, max_step: float = 0.0025):
        self.params = nominal
        self.torques = torques
        self.sd: State = state_from_sequence(sd0, "reference initial state")
        self.time = 0.0
        if not max_step > 0:
            raise ConfigError(f"max_step: must be > 0 s, got {max_step!r}")
        self.max_step = max_step
        self._p = params_row(nominal)
        self._wk = np.empty((5, 10))

    def rate(self, t: float, sd: Sequence[float], t_step: float | None = None) -> State:
        """Exact ``sd'`` at ``(t, sd)`` (discrete branches chosen at ``t_step``, default ``t``)."""
        out = np.empty(10)
        law.ref_rate(t, np.array(sd, dtype=np.float64), self._p, np.array(self.torques.row()), self.torques.schedule(),
                     t if t_step is None else t_step, out)
        return tuple(out.tolist())

    def sample(self) -> ReferenceSample:
        """Reference state and its derivative at the current time."""
        return ReferenceSample(self.sd, self.rate(self.time, self.sd))

    def step(self, dt: float) -> ReferenceSample:
        """Advance by ``dt`` [s] and return the new sample (the interface guidance also has)."""
        self.advance(dt)
        return self.sample()

    def advance(self, dt: float) -> None:
        """``ceil(dt / max_step)`` RK4 sub-steps of the nominal model under the reference torques."""
        sd = np.array(self.sd, dtype=np.float64)
        self.time = law.ref_step(sd, self.time, self._p, np.array(self.torques.row()), self.torques.schedule(), dt,
                                 substeps(dt, self.max_step), self._wk)
        self.sd = tuple(sd.tolist())
