"""FMU state save/restore and serialization, reset, and independent instances (FMI 2 and 3)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import STATE_NAMES, VehicleParams
from plant_fmu import build
from plant_fmu.plant import FmuPlant
from plant_fmu.testing import excitation, instantiate

S0 = (0.0, 0.0, 5.0, 0.05, 0.3, 1.2, 0.0, 0.0, 0.0, 0.01)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    cache = tmp_path_factory.getbasetemp() / "fmu-cache"
    return {v: build.cached_fmu(v, cache=cache) for v in (2, 3)}


class Raw:
    """Minimal version-independent wrapper of a raw fmpy co-simulation FMU."""

    def __init__(self, path, version, state0=S0, params=None, h=0.0025):
        self.v = version
        self.fmu, self.vr = instantiate(path, version, "cs")
        self.t = 0.0
        self.configure(state0, params or VehicleParams(), h)

    def set(self, names, values):
        vrs = [self.vr[n] for n in names]
        (self.fmu.setReal if self.v == 2 else self.fmu.setFloat64)(vrs, list(values))

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return tuple((self.fmu.getReal if self.v == 2 else self.fmu.getFloat64)(vrs))

    def configure(self, state0, params, h):
        self.set([n + "0" for n in STATE_NAMES], state0)
        self.set(list(params.to_dict()), list(params.to_dict().values()))
        self.set(["h"], [h])
        if self.v == 2:
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def run(self, seconds, dt=0.01):
        for _ in range(int(round(seconds / dt))):
            tau, cur = excitation(self.t, self.get(STATE_NAMES))
            self.set(["tau_u", "tau_q", "tau_r", "current_n", "current_e", "current_d"], (*tau, *cur))
            self.fmu.doStep(self.t, dt)
            self.t += dt
        return self.get(STATE_NAMES)

    def get_state(self):
        return self.fmu.getFMUstate() if self.v == 2 else self.fmu.getFMUState()

    def set_state(self, s):
        (self.fmu.setFMUstate if self.v == 2 else self.fmu.setFMUState)(s)

    def free_state(self, s):
        (self.fmu.freeFMUstate if self.v == 2 else self.fmu.freeFMUState)(s)

    def serialize(self, s) -> bytes:
        return bytes(self.fmu.serializeFMUstate(s) if self.v == 2 else self.fmu.serializeFMUState(s))

    def deserialize(self, b):
        return self.fmu.deSerializeFMUstate(b) if self.v == 2 else self.fmu.deserializeFMUState(b)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_get_set_fmu_state_replays_exactly(fmus, version):
    fmu = Raw(fmus[version], version)
    fmu.run(3.0)
    saved, t_saved = fmu.get_state(), fmu.t
    first = fmu.run(3.0)
    fmu.set_state(saved)
    fmu.t = t_saved
    assert fmu.get(STATE_NAMES) != first
    second = fmu.run(3.0)
    assert second == first  # bit-identical replay
    fmu.free_state(saved)
    fmu.close()


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_restores_in_another_instance(fmus, version):
    a = Raw(fmus[version], version)
    a.run(2.0)
    blob, t_saved = a.serialize(a.get_state()), a.t
    assert isinstance(blob, bytes) and len(blob) > 8 * 48
    expected = a.run(2.0)
    b = Raw(fmus[version], version, state0=(9, 9, 9, 0, 0, 0, 0, 0, 0, 0))
    st = b.deserialize(blob)
    b.set_state(st)
    b.t = t_saved
    assert b.run(2.0) == expected
    b.free_state(st)
    # corrupted or truncated buffers are refused, not trusted
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        b.deserialize(blob[:-1])
    with pytest.raises(FMICallException):
        b.deserialize(b"\0" * len(blob))
    a.close()
    b.close()


@pytest.mark.parametrize("version", [2, 3])
def test_reset_returns_to_start_values(fmus, version):
    fmu = Raw(fmus[version], version, state0=(1, 2, 3, 0.1, 0.2, 2.0, 0, 0, 0, 0))
    fmu.run(2.0)
    fmu.fmu.reset()
    # after reset the defaults are back (Table A1, zero initial state, h = 0.0025)
    assert fmu.get(["m11", "G", "h", "u0"]) == (1116.0, 69.42, 0.0025, 0.0)
    if version == 2:
        fmu.fmu.setupExperiment(startTime=0.0)
    fmu.configure(S0, VehicleParams(), 0.0025)
    assert fmu.get(STATE_NAMES) == S0
    fresh = Raw(fmus[version], version)
    assert fmu.run(2.0) == fresh.run(2.0)
    fmu.close()
    fresh.close()


@pytest.mark.parametrize("version", [2, 3])
def test_two_independent_instances_in_one_process(fmus, version):
    pa, pb = VehicleParams(), VehicleParams(m11=800.0, d66=900.0)
    sa, sb = S0, (10.0, -4.0, 2.0, -0.1, 2.0, 0.5, 0.1, 0.0, 0.0, -0.02)
    refs = [PythonPlant(pa, sa), PythonPlant(pb, sb, max_step=0.001)]
    duts = [FmuPlant(pa, sa, fmi_version=version, fmu_path=fmus[version]),
            FmuPlant(pb, sb, max_step=0.001, fmi_version=version, fmu_path=fmus[version])]
    for _ in range(500):  # interleaved steps
        for ref, dut in zip(refs, duts):
            tau, cur = excitation(ref.time, ref.state)
            ref.set_inputs(tau, cur)
            dut.set_inputs(tau, cur)
            assert np.max(np.abs(np.subtract(ref.step(0.01), dut.step(0.01)))) <= 1e-9
    assert np.max(np.abs(np.subtract(duts[0].state, duts[1].state))) > 1.0
    duts[0].close()
    # closing one does not disturb the other
    refs[1].set_inputs((100.0, 0.0, 0.0))
    duts[1].set_inputs((100.0, 0.0, 0.0))
    assert np.max(np.abs(np.subtract(refs[1].step(0.5), duts[1].step(0.5)))) <= 1e-9
    duts[1].close()


def test_fmi2_and_fmi3_instances_side_by_side(fmus):
    a = FmuPlant(VehicleParams(), S0, fmi_version=2, fmu_path=fmus[2])
    b = FmuPlant(VehicleParams(), S0, fmi_version=3, fmu_path=fmus[3])
    for _ in range(300):
        tau, cur = excitation(a.time, a.state)
        a.set_inputs(tau, cur)
        b.set_inputs(tau, cur)
        assert a.step(0.01) == b.step(0.01)
    a.close()
    b.close()
    a.close()  # idempotent


def test_fmi3_independent_variable_time(fmus):
    fmu = Raw(fmus[3], 3)
    fmu.run(0.5)
    t, x = fmu.fmu.getFloat64([build.TIME_VR3, fmu.vr["x"]])
    assert t == pytest.approx(0.5) and x == fmu.get(["x"])[0]
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):  # the independent variable cannot be set
        fmu.fmu.setFloat64([build.TIME_VR3], [3.0])
    fmu.close()


def test_time_vr_matches_the_c_glue():
    import re

    text = (build.C_DIR / "fmi3_glue.c").read_text()
    assert int(re.search(r"#define TIME_VR (\d+)u", text).group(1)) == build.TIME_VR3
