"""The conventional baseline controller: a cascade PID speed / depth / heading autopilot (docs/pid.md).

:class:`PidController` is the facade of the compiled law (:mod:`autopilot.core.law.pid`), with the
interface the harness, the batched simulator and the daemon use for the adaptive controller
(``step``, ``evaluate``, ``allocation_for``, the summary's counters), so that both fly the same runs.
Its gains come from :class:`autopilot.core.pid_gains.PidSettings` by pole placement; it flies the
nominal model (no estimates: its estimate ratios are 1, as the logs report them). Pure: no I/O.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .allocation import ActuatorLayout
from .controller import (
    ControlOutput, ReferenceSample, _inputs, _linear_arrays, _refusal, gains_row, produce_and_freeze,
    true_parameter_vectors,
)
from .dynamics import params_row
from .law import pid as law
from .law import step as tick
from .law.torque import CHANNELS
from .params import VehicleParams
from .pid_gains import PidSettings, pid_gains_row


class _NominalChannel:
    """One channel's parameter vector as the logs read an adaptive channel's (``theta_hat``)."""

    def __init__(self, values):
        self.theta_hat = list(values)
        self.nominal = tuple(values)


class PidController:
    """The cascade PID baseline on the nominal model ``nominal``; ``actuators``: the layout whose
    saturation holds the integrals (clamping anti-windup), None: only the command limits do."""

    kind = "pid"
    current_compensation = False
    steering_priority_steps = 0

    def __init__(self, nominal: VehicleParams, settings: PidSettings | None = None,
                 actuators: ActuatorLayout | None = None):
        self.nominal = nominal
        self.settings = settings or PidSettings()
        self.actuators = actuators
        self.capacity = None if actuators is None else tuple(actuators.capacity())
        #: the compiled law's gains (law.pid P_* columns)
        self.pid_row = pid_gains_row(self.settings, nominal, self.capacity)
        self.pid_mem = np.zeros(law.N_PID_MEM)  #: integrals, errors, saturation flags (law.pid M_*)
        self.frozen_steps = 0  #: steps at which some integral was held (anti-windup)
        self._nom_row = params_row(nominal)
        # the adaptive law's arrays, which the batched simulator carries for every run: here the
        # nominal parameter vectors (ratio 1) and a default gains row, unused by the PID
        truth = [v for vec in true_parameter_vectors(nominal) for v in vec]
        self._est, self._nominal = np.array(truth), np.array(truth)
        self._lo, self._hi, self._gamma = np.array(truth), np.array(truth), np.zeros(22)
        self._mem = np.zeros(tick.N_MEM)
        self.gains_row = gains_row_default()
        self.surge, self.pitch, self.yaw = (_NominalChannel(truth[j0:j1]) for j0, j1 in ((0, 5), (5, 14), (14, 22)))
        self._s, self._out = np.empty(10), np.zeros(4)
        self._frozen, self._achieved = np.zeros(3), np.zeros(3)
        self._linear = _linear_arrays(actuators)
        self._last_allocation = None

    def step(self, state: Sequence[float], ref: ReferenceSample, dt: float) -> ControlOutput:
        """Torques for the measured ``state`` and reference ``ref``; then the integrals advance by
        ``dt`` [s]. Raises :class:`autopilot.core.controller.ControllerInputError` as the adaptive
        controller does (non-finite input, pitch beyond the guard); the integrals are then untouched."""
        meas, sd, sdd = _inputs(state, ref)
        out = self._out
        status = law.pid_begin(meas, sd, sdd, self.pid_row, self._nom_row, self.pid_mem, self._s, out)
        if status != tick.OK:
            raise _refusal(status, state, ref, out[:3].tolist())
        result = ControlOutput(out[0].item(), out[1].item(), out[2].item(), None, 0.0, 0.0, 0.0)
        if dt > 0.0:
            self._allocate_and_integrate(result, self._s[5].item(), dt)
        return result

    def _allocate_and_integrate(self, out: ControlOutput, u: float, dt: float) -> None:
        """The allocation of the demand (compiled where the layout has a closed form), which axes
        it could not reproduce, and the integrals of the others."""
        demand = (out.tau_u, out.tau_q, out.tau_r)
        frozen = self._frozen
        solved = produce_and_freeze(self.actuators, self._linear, demand, u, self._out[:3], self._achieved, frozen)
        if solved is not None:
            self._last_allocation = (demand, u, solved)
        self.frozen_steps += law.pid_finish(frozen, dt, self.pid_mem)

    def evaluate(self, state: Sequence[float], ref: ReferenceSample) -> ControlOutput:
        """The torques at ``state`` without advancing the integrals (raises as :meth:`step`)."""
        meas, sd, sdd = _inputs(state, ref)
        mem, out = self.pid_mem.copy(), np.zeros(4)
        status = law.pid_eval(meas, sd, sdd, self.pid_row, self._nom_row, mem, out)
        if status != tick.OK:
            raise _refusal(status, state, ref, out[:3].tolist())
        return ControlOutput(out[0].item(), out[1].item(), out[2].item(), None, 0.0, 0.0, 0.0)

    def allocation_for(self, layout: ActuatorLayout, demand: Sequence[float], u: float):
        """The allocation this step made of ``demand`` at ``u`` on ``layout``, or None (as
        :meth:`autopilot.core.controller.AdaptiveController.allocation_for`)."""
        last = self._last_allocation
        if last is not None and layout is self.actuators and last[0] == tuple(demand) and last[1] == u:
            return last[2]
        return None

    @property
    def current_ned(self) -> tuple[float, float, float]:
        """No current estimate: zeros."""
        return (0.0, 0.0, 0.0)

    def estimate_ratios(self) -> list[float]:
        """The 22 ratios of the model the PID flies to the nominal one: all 1."""
        return (self._est / self._nominal).tolist()

    def estimates(self) -> dict[str, tuple[float, ...]]:
        return {"surge": tuple(self.surge.theta_hat), "pitch": tuple(self.pitch.theta_hat),
                "yaw": tuple(self.yaw.theta_hat)}

    def estimate_lists(self) -> tuple[list[float], list[float], list[float]]:
        """The surge, pitch and yaw parameter vectors the PID flies (the nominal ones) as new lists,
        as :meth:`AdaptiveController.estimate_lists` gives its estimates to the flight log."""
        e = self._est.tolist()
        (a, b), (c, d), (f, g) = CHANNELS
        return e[a:b], e[c:d], e[f:g]


def gains_row_default() -> np.ndarray:
    """The adaptive law's default gains row (the batch's per-run column block; the PID reads none of it)."""
    from .controller import ControllerGains

    return gains_row(ControllerGains())
