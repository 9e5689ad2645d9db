"""``FmuPlant``: the plant FMU in a standard fmpy co-simulation loop, with PythonPlant's interface.

::

    plant = FmuPlant(VehicleParams(), state0, max_step=0.0025, fmi_version=2)
    plant.set_inputs((tau_u, tau_q, tau_r), current_ned=(0.2, 0.0, 0.0))
    state = plant.step(0.01)      # 10-tuple (x, y, z, theta, psi, u, v, w, q, r)
    plant.close()

``thrusters=ThrusterDynamics(time_constant_s=0.2, rate_limit=(5000.0, 4000.0, 8000.0))`` sets the
FMU's thruster lag and rate limits (off by default: the commanded forces act at once);
``actuators=PlantActuators(...)`` (:mod:`autopilot.core.plant_actuators`) its fins, servos, stall,
thrust limit and net buoyancy, the fins commanded by ``set_inputs(..., fin_cmd=(...))``.

Per step it makes exactly one set-real call (the 6 inputs), one doStep and one get-real call (the 10
outputs). The value references and the ctypes buffers are built once, and the calls go straight to
the C functions fmpy loaded from the FMU (fmpy's high-level ``setReal``/``getReal`` build new ctypes
arrays on every call, which costs more than the step itself).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import threading
from collections import deque
from dataclasses import dataclass
from math import isfinite
from pathlib import Path
from typing import Sequence

from autopilot.core.params import STATE_NAMES, VehicleParams
from autopilot.core.plant_actuators import PlantActuators

from .build import cached_fmu

INPUT_NAMES: tuple[str, ...] = ("tau_u", "tau_q", "tau_r", "current_n", "current_e", "current_d")
START_NAMES: tuple[str, ...] = tuple(n + "0" for n in STATE_NAMES)

State = tuple[float, ...]


@dataclass(frozen=True)
class ThrusterDynamics:
    """The plant FMU's thruster parameters: the forces that act follow the commanded ones through a
    first-order lag ``time_constant_s`` [s] and at most ``rate_limit`` = (surge [N/s], pitch
    [N m/s], yaw [N m/s]) of change; 0 is none (the default: the commands act at once)."""

    time_constant_s: float = 0.0
    rate_limit: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        values = (self.time_constant_s, *self.rate_limit)
        if len(self.rate_limit) != 3 or not all(isfinite(v) and v >= 0 for v in values):
            raise ValueError(f"thruster dynamics: time constant and 3 rate limits must be finite and >= 0, "
                             f"got {self.time_constant_s!r}, {self.rate_limit!r}")

    @property
    def is_off(self) -> bool:
        return self.time_constant_s == 0 and not any(self.rate_limit)

    def fmu_values(self) -> dict[str, float]:
        return {"thruster_time_constant": float(self.time_constant_s),
                **{f"thruster_rate_{a}": float(v) for a, v in zip("uqr", self.rate_limit)}}


FORCE_NAMES: tuple[str, ...] = ("thrust_tau_u", "thrust_tau_q", "thrust_tau_r")


class FmuError(RuntimeError):
    """An FMI call returned Error/Fatal (the FMU's log messages are appended)."""


_extract_lock = threading.Lock()
_extracted: dict[tuple[str, float], tuple[str, object]] = {}


def _cleanup() -> None:
    for d, _ in list(_extracted.values()):
        shutil.rmtree(d, ignore_errors=True)
    _extracted.clear()


atexit.register(_cleanup)


def load_fmu(path: str | os.PathLike[str]) -> tuple[str, object]:
    """(unzip directory, fmpy model description) of an FMU, extracted once per process and file version."""
    from fmpy import extract, read_model_description

    p = os.path.abspath(path)
    key = (p, os.path.getmtime(p))
    with _extract_lock:
        if key not in _extracted:
            md = read_model_description(p)
            _extracted[key] = (extract(p), md)
        return _extracted[key]


class FmuPlant:
    """The vehicle simulated by the plant FMU (co-simulation), a drop-in for ``PythonPlant``.

    ``step(dt)`` advances one communication step of ``dt`` [s]; the FMU sub-steps with RK4 exactly as
    PythonPlant does (``n = max(1, ceil(dt/h - 1e-9))``, ``h = max_step``), so the two agree to
    round-off. ``fmu_path`` overrides the cached build (see :func:`plant_fmu.build.cached_fmu`).
    """

    def __init__(
        self,
        params: VehicleParams,
        state0: Sequence[float],
        max_step: float = 0.0025,
        fmi_version: int = 2,
        *,
        fmu_path: str | os.PathLike[str] | None = None,
        instance_name: str = "auv",
        thrusters: ThrusterDynamics | None = None,
        actuators: PlantActuators | None = None,
    ):
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        if fmi_version not in (2, 3):
            raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
        state0 = tuple(float(v) for v in state0)
        if len(state0) != 10:
            raise ValueError(f"state0 needs 10 values ({' '.join(STATE_NAMES)}), got {len(state0)}")
        if not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 s, got {max_step!r}")
        self.params = params
        self.max_step = float(max_step)
        self.fmi_version = fmi_version
        self.fmu_path = Path(fmu_path) if fmu_path is not None else cached_fmu(fmi_version)
        self.tau: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.current_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.time = 0.0
        self.state: State = state0
        #: the FMU's recent log messages (status, category, text)
        self.log_messages: deque[tuple[int, str, str]] = deque(maxlen=50)
        self._closed = True

        unzipdir, md = load_fmu(self.fmu_path)
        if not md.fmiVersion.startswith(str(fmi_version)):
            raise ValueError(f"{self.fmu_path} is an FMI {md.fmiVersion} FMU, not FMI {fmi_version}")
        vr = {v.name: v.valueReference for v in md.modelVariables}
        common = dict(
            guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        if fmi_version == 2:
            from .fmi2_logging import callbacks

            fmu = FMU2Slave(**common)
            cb, self._log_token = callbacks(
                lambda status, category, message: self.log_messages.append((status, category, message)))
            self._callbacks = cb
            self._call(fmu.instantiate, callbacks=cb)
            self._call(fmu.setupExperiment, startTime=0.0)
        else:
            fmu = FMU3Slave(**common)
            self._call(fmu.instantiate, logMessage=self._log3)
        self._fmu = fmu
        self._closed = False

        values = {**params.to_dict(), **dict(zip(START_NAMES, state0)), "h": self.max_step}
        if thrusters is not None:
            values.update(thrusters.fmu_values())
        n_fins = 0
        #: the plant's actuators beyond ideal forces (None: none), as PythonPlant's
        self.actuators = None if actuators is None or actuators.is_ideal else actuators
        if self.actuators is not None:
            values.update(actuators.fmu_values())
            n_fins = len(actuators.fins)
        #: the fins' commands and deflections [rad] (the servos' outputs), in the fins' order
        self.fin_cmd: tuple[float, ...] = (0.0,) * n_fins
        self.fin_angles: tuple[float, ...] = (0.0,) * n_fins
        self._vr = vr
        names = list(values)
        setter = fmu.setReal if fmi_version == 2 else fmu.setFloat64
        try:
            self._call(setter, [vr[n] for n in names], [values[n] for n in names])
            if fmi_version == 2:
                self._call(fmu.enterInitializationMode)
            else:
                self._call(fmu.enterInitializationMode, startTime=0.0)
            self._call(fmu.exitInitializationMode)
        except BaseException:
            self.close()
            raise

        in_names = INPUT_NAMES + tuple(f"fin{k}_cmd" for k in range(1, n_fins + 1))
        out_names = STATE_NAMES + tuple(f"fin{k}_angle" for k in range(1, n_fins + 1))
        n_in, n_out = len(in_names), len(out_names)
        self._in_vr = (ctypes.c_uint32 * n_in)(*[vr[n] for n in in_names])
        self._out_vr = (ctypes.c_uint32 * n_out)(*[vr[n] for n in out_names])
        self._in = (ctypes.c_double * n_in)()
        self._out = (ctypes.c_double * n_out)()
        f = fmu._functions
        c = self._component = fmu.component
        if fmi_version == 2:
            self._set, self._get, self._do = f["fmi2SetReal"], f["fmi2GetReal"], f["fmi2DoStep"]
            self._set_args = (c, self._in_vr, n_in, self._in)
            self._get_args = (c, self._out_vr, n_out, self._out)
            self._do_tail: tuple = (1,)  # noSetFMUStatePriorToCurrentPoint
        else:
            self._set, self._get, self._do = f["fmi3SetFloat64"], f["fmi3GetFloat64"], f["fmi3DoStep"]
            self._set_args = (c, self._in_vr, n_in, self._in, n_in)
            self._get_args = (c, self._out_vr, n_out, self._out, n_out)
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last = ctypes.c_double()
            self._do_tail = (True, *[ctypes.byref(b) for b in self._flags], ctypes.byref(self._last))
        self._read_state()

    # -- logging -----------------------------------------------------------------------------------
    def _log2(self, env, instance_name, status, category, message):  # noqa: ANN001 - ctypes callback
        self.log_messages.append((int(status), _s(category), _s(message)))

    def _log3(self, env, status, category, message):  # noqa: ANN001 - ctypes callback
        self.log_messages.append((int(status), _s(category), _s(message)))

    def _fail(self, what: str, status: int) -> FmuError:
        log = "; ".join(m for _, _, m in list(self.log_messages)[-3:])
        return FmuError(f"{what} failed with FMI status {status}" + (f": {log}" if log else ""))

    def _call(self, fn, *args, **kwargs):  # noqa: ANN001
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args, **kwargs)
        except FMICallException as exc:
            raise self._fail(getattr(fn, "__name__", "FMI call"), getattr(exc, "status", -1)) from None

    # -- PythonPlant interface ---------------------------------------------------------------------
    def set_inputs(self, tau: Sequence[float], current_ned: Sequence[float] = (0.0, 0.0, 0.0),
                   fin_cmd: Sequence[float] | None = None) -> None:
        tu, tq, tr = tau
        cn, ce, cd = current_ned
        self.tau = (float(tu), float(tq), float(tr))
        self.current_ned = (float(cn), float(ce), float(cd))
        if fin_cmd is not None:
            cmd = tuple(float(v) for v in fin_cmd)
            if len(cmd) != len(self.fin_cmd):
                raise ValueError(f"fin_cmd: expected {len(self.fin_cmd)} fin angles [rad], got {fin_cmd!r}")
            self.fin_cmd = cmd
        self._in[:] = (*self.tau, *self.current_ned, *self.fin_cmd)

    def step(self, dt: float) -> State:
        """Advance one communication step of ``dt`` [s]: one set-inputs, one doStep, one get-outputs."""
        if self._closed:
            raise FmuError("step() on a closed FmuPlant")
        rc = self._set(*self._set_args)
        if rc > 1:
            raise self._fail("set inputs", rc)
        rc = self._do(self._component, self.time, dt, *self._do_tail)
        if rc > 1:
            raise self._fail(f"doStep(t={self.time}, dt={dt})", rc)
        self.time += dt
        rc = self._get(*self._get_args)
        if rc > 1:
            raise self._fail("get outputs", rc)
        if self.fin_angles:
            out = tuple(self._out)
            self.state, self.fin_angles = out[:10], out[10:]
        else:
            self.state = tuple(self._out)
        return self.state

    def thrust_forces(self) -> tuple[float, float, float]:
        """(tau_u [N], tau_q, tau_r [N m]) the thrusters produce now (after the lag and rate limit)."""
        return tuple(self._call(self._fmu.getReal if self.fmi_version == 2 else self._fmu.getFloat64,
                                [self._vr[n] for n in FORCE_NAMES]))  # type: ignore[return-value]

    def _read_state(self) -> State:
        rc = self._get(*self._get_args)
        if rc > 1:
            raise self._fail("get outputs", rc)
        out = tuple(self._out)
        self.state, self.fin_angles = out[:10], out[10:]
        return self.state

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._fmu.terminate()
        except Exception:
            pass
        self._fmu.freeInstance()
        token = getattr(self, "_log_token", None)
        if token is not None:
            from .fmi2_logging import release

            release(token)

    def __enter__(self) -> "FmuPlant":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _s(b: bytes | None) -> str:
    return b.decode("utf-8", "replace") if b else ""
