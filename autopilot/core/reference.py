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
    """The reference trajectory: nominal model + reference torques, RK4 with sub-steps of ``max_step`` [s].

    Per control tick the sample's rate is computed once: ``sample`` keeps it until the state, the
    time or the torque law's settings change, and ``advance`` reuses it as the first RK4 stage (the
    same compiled call on the same inputs, so the same floats as computing it again)."""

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
        self._sd_arr, self._sd_of = np.array(self.sd, dtype=np.float64), self.sd  #: ``sd`` as the law reads it
        self._settings: tuple = ()  #: (row, depth schedule) the arrays below were built from
        self._rc = self._sched = None
        self._sample: ReferenceSample | None = None  #: the sample at (``time``, ``sd``); its rate is ``_wk[0]``
        self._sample_key: tuple = ()

    def rate(self, t: float, sd: Sequence[float], t_step: float | None = None) -> State:
        """Exact ``sd'`` at ``(t, sd)`` (discrete branches chosen at ``t_step``, default ``t``)."""
        out = np.empty(10)
        rc, sched = self._law_arrays()
        law.ref_rate(t, np.array(sd, dtype=np.float64), self._p, rc, sched, t if t_step is None else t_step, out)
        return tuple(out.tolist())

    def sample(self) -> ReferenceSample:
        """Reference state and its derivative at the current time."""
        rc, sched = self._law_arrays()
        if not self._holds_sample(rc):
            k1 = self._wk[0]
            law.ref_rate(self.time, self._state_array(), self._p, rc, sched, self.time, k1)
            self._sample, self._sample_key = ReferenceSample(self.sd, tuple(k1.tolist())), (self.time, self.sd, rc)
        return self._sample

    def step(self, dt: float) -> ReferenceSample:
        """Advance by ``dt`` [s] and return the new sample (the interface guidance also has)."""
        self.advance(dt)
        return self.sample()

    def advance(self, dt: float) -> None:
        """``ceil(dt / max_step)`` RK4 sub-steps of the nominal model under the reference torques."""
        rc, sched = self._law_arrays()
        k1_given = self._holds_sample(rc)  # _wk[0] is the rate at (time, sd) under these settings
        sd = self._state_array()
        self.time = law.ref_step(sd, self.time, self._p, rc, sched, dt, substeps(dt, self.max_step), self._wk,
                                 k1_given)
        self.sd = self._sd_of = tuple(sd.tolist())
        self._sample = None

    def _holds_sample(self, rc: np.ndarray) -> bool:
        """The held sample is the one at (``time``, ``sd``) under the settings ``rc``."""
        key = self._sample_key
        return self._sample is not None and key[0] == self.time and key[1] is self.sd and key[2] is rc

    def _state_array(self) -> np.ndarray:
        """``sd`` as a float64 vector (rebuilt only if ``sd`` was replaced from outside)."""
        if self._sd_of is not self.sd:
            self._sd_arr, self._sd_of = np.array(self.sd, dtype=np.float64), self.sd
        return self._sd_arr

    def _law_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The torque law's settings and depth schedule as the compiled law reads them, rebuilt
        only when guidance has changed them (a new row array: a held sample is then stale)."""
        settings = (self.torques.row(), getattr(self.torques, "depth_schedule", None))
        if settings != self._settings:
            self._settings = settings
            self._rc, self._sched = np.array(settings[0]), self.torques.schedule()
        return self._rc, self._sched
