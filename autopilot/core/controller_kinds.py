"""The controller of a run or a flight, by kind: the adaptive law (``saturated``, ``unsaturated``)
or the PID baseline (``pid``), built from the same arguments wherever a controller is made
(the harness, the batched simulator, the daemon)."""

from __future__ import annotations

from .controller import CONTROLLER_KINDS, AdaptiveController
from .params import ConfigError
from .pid import PidController


def make_controller(kind: str, nominal, gains=None, estimate_factor: float = 0.4, *, pid=None, actuators=None,
                    **adaptive):
    """``AdaptiveController(nominal, gains, kind, estimate_factor, actuators=..., **adaptive)``, or for
    ``kind == "pid"`` a :class:`PidController` on ``nominal`` with the settings ``pid``
    (:class:`autopilot.core.pid_gains.PidSettings`, None: the defaults) and the same ``actuators``;
    the adaptive law's own options (``gains``, estimates, current compensation) do not apply to it."""
    if kind == "pid":
        return PidController(nominal, pid, actuators)
    if kind not in CONTROLLER_KINDS:
        raise ConfigError(f"controller: expected one of {', '.join(CONTROLLER_KINDS)}, got {kind!r}")
    return AdaptiveController(nominal, gains, kind, estimate_factor, actuators=actuators, **adaptive)
