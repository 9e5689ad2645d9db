"""Helpers shared by the FMU tests and the benchmark (not needed for normal use).

* :func:`excitation`: time-varying, state-dependent test inputs (a weak pitch/yaw stabiliser plus
  sinusoids) that keep the open-loop-unstable vehicle bounded for 100 s.
* :class:`MeRk4Plant`: drives the FMU through its **Model Exchange** interface with the same RK4
  code as PythonPlant (``autopilot.core.dynamics.rk4_step``) and the same sub-step rule; only the
  right-hand side comes from the FMU (``fmi2GetDerivatives`` / ``fmi3GetContinuousStateDerivatives``).
  The FMU's C right-hand side is bit-compatible with the Python one, so the two agree to round-off.
"""

from __future__ import annotations

import ctypes
import math
import os
from typing import Sequence

from autopilot.core.dynamics import rk4_step, substeps
from autopilot.core.params import STATE_NAMES, VehicleParams

from .plant import INPUT_NAMES, START_NAMES, load_fmu


def excitation(t: float, s: Sequence[float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(tau, current_ned) at time ``t`` [s] for state ``s``: rich, time-varying and bounded."""
    th, q, r = s[3], s[8], s[9]
    tau = (
        300.0 + 150.0 * math.sin(0.3 * t),
        -3000.0 * th - 4000.0 * q + 200.0 * math.sin(0.4 * t),
        -3000.0 * (r - 0.05 * math.sin(0.1 * t)),
    )
    current = (0.3 * math.sin(0.05 * t), 0.2, 0.01 * math.cos(0.2 * t))
    return tau, current


class MeRk4Plant:
    """PythonPlant's interface over the FMU's Model Exchange interface (fixed-step RK4, see module doc)."""

    def __init__(
        self,
        fmu_path: str | os.PathLike[str],
        fmi_version: int,
        params: VehicleParams,
        state0: Sequence[float],
        max_step: float = 0.0025,
    ):
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model

        unzipdir, md = load_fmu(fmu_path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU2Model if fmi_version == 2 else FMU3Model
        self.fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.modelExchange.modelIdentifier,
                       instanceName="me")
        self.fmi_version = fmi_version
        self.max_step = float(max_step)
        self.time = 0.0
        fmu = self.fmu
        fmu.instantiate()
        values = {**params.to_dict(), **dict(zip(START_NAMES, state0)), "h": self.max_step}
        if fmi_version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.setReal([self.vr[n] for n in values], list(values.values()))
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.newDiscreteStates()
        else:
            fmu.setFloat64([self.vr[n] for n in values], list(values.values()))
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        self._x = (ctypes.c_double * 10)()
        self._dx = (ctypes.c_double * 10)()
        fmu.getContinuousStates(self._x, 10)
        self.state = tuple(self._x)
        if self.state != tuple(float(v) for v in state0):
            raise AssertionError(f"ME initial state {self.state} != {tuple(state0)}")

    def set_inputs(self, tau: Sequence[float], current_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        vals = [float(v) for v in (*tau, *current_ned)]
        vrs = [self.vr[n] for n in INPUT_NAMES]
        if self.fmi_version == 2:
            self.fmu.setReal(vrs, vals)
        else:
            self.fmu.setFloat64(vrs, vals)

    def _f(self, t: float, s: Sequence[float]) -> tuple[float, ...]:
        fmu = self.fmu
        fmu.setTime(t)
        self._x[:] = s
        fmu.setContinuousStates(self._x, 10)
        if self.fmi_version == 2:
            fmu.getDerivatives(self._dx, 10)
        else:
            fmu.getContinuousStateDerivatives(self._dx, 10)
        return tuple(self._dx)

    def step(self, dt: float) -> tuple[float, ...]:
        n = substeps(dt, self.max_step)
        h = dt / n
        s = self.state
        for i in range(n):
            s = rk4_step(self._f, self.time + i * h, s, h)
        # hand the accepted state back to the FMU, as any ME integrator does after a step
        self.fmu.setTime(self.time + dt)
        self._x[:] = s
        self.fmu.setContinuousStates(self._x, 10)
        self.fmu.completedIntegratorStep()
        self.state = s
        self.time += dt
        return s

    def outputs(self) -> tuple[float, ...]:
        """The FMU's output variables x..r (must equal the ME state)."""
        vrs = [self.vr[n] for n in STATE_NAMES]
        return tuple(self.fmu.getReal(vrs) if self.fmi_version == 2 else self.fmu.getFloat64(vrs))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def instantiate(fmu_path: str | os.PathLike[str], fmi_version: int, kind: str = "cs", logs: list | None = None,
                instance_name: str = "t"):
    """A raw fmpy FMU object (FMU2Slave/FMU2Model/FMU3Slave/FMU3Model), instantiated, not initialized.

    Log messages are appended to ``logs`` as (status, category, message). Returns (fmu, vr-by-name).
    """
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    unzipdir, md = load_fmu(fmu_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    sink = logs if logs is not None else []
    cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave, (3, "me"): FMU3Model}[(fmi_version, kind)]
    fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="AUVPlant", instanceName=instance_name)
    if fmi_version == 2:
        from .fmi2_logging import callbacks

        cb, _ = callbacks(lambda status, category, message: sink.append((status, category, message)))
        fmu._test_callbacks = cb  # keep alive
        fmu.instantiate(callbacks=cb)
        fmu.setupExperiment(startTime=0.0)
    else:
        def log3(env, status, category, message):  # noqa: ANN001
            sink.append((status, (category or b"").decode(), (message or b"").decode()))

        fmu.instantiate(logMessage=log3)
    return fmu, vr
