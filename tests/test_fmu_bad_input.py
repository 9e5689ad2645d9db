"""Non-physical parameters and non-finite inputs are refused with an FMI error and a log message."""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from autopilot.core.params import STATE_NAMES, VehicleParams
from plant_fmu import build
from plant_fmu.plant import FmuError, FmuPlant
from plant_fmu.testing import instantiate

ERROR = 3


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    cache = tmp_path_factory.getbasetemp() / "fmu-cache"
    return {v: build.cached_fmu(v, cache=cache) for v in (2, 3)}


def setter(fmu, version):
    return fmu.setReal if version == 2 else fmu.setFloat64


def enter_init(fmu, version):
    if version == 2:
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("kind", ["cs", "me"])
@pytest.mark.parametrize(
    "name, value, words",
    [
        ("m11", -1116.0, "mass"),
        ("m55", 0.0, "mass"),
        ("m22", math.nan, "not finite"),
        ("d11", -1.0, "damping"),
        ("G", math.inf, "not finite"),
        ("h", 0.0, "step"),
        ("theta0", 1.6, "theta0"),
        ("u0", math.nan, "not finite"),
        ("tau_u", math.nan, "not finite"),
        ("current_e", -math.inf, "not finite"),
    ],
)
def test_bad_value_is_refused_and_logged(fmus, version, kind, name, value, words):
    logs: list = []
    fmu, vr = instantiate(fmus[version], version, kind, logs)
    with pytest.raises(FMICallException) as exc:
        setter(fmu, version)([vr[name]], [value])
    assert exc.value.status == ERROR
    assert any(status == ERROR and name in msg and words in msg for status, _, msg in logs), logs
    # nothing was stored: the start value is intact and the FMU still initializes and runs
    get = fmu.getReal if version == 2 else fmu.getFloat64
    assert not math.isnan(get([vr[name]])[0])
    enter_init(fmu, version)
    fmu.exitInitializationMode()
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_a_refused_call_changes_nothing(fmus, version):
    fmu, vr = instantiate(fmus[version], version)
    with pytest.raises(FMICallException):
        setter(fmu, version)([vr["m11"], vr["m22"]], [500.0, -1.0])
    get = fmu.getReal if version == 2 else fmu.getFloat64
    assert get([vr["m11"], vr["m22"]]) == [1116.0, 2133.0]
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_nan_input_during_the_run_is_an_error_not_a_nan_state(fmus, version):
    logs: list = []
    fmu, vr = instantiate(fmus[version], version, "cs", logs)
    setter(fmu, version)([vr["u0"]], [1.0])
    enter_init(fmu, version)
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.01)
    with pytest.raises(FMICallException) as exc:
        setter(fmu, version)([vr["tau_q"]], [math.nan])
    assert exc.value.status == ERROR and any("tau_q" in m for _, _, m in logs)
    fmu.doStep(0.01, 0.01)  # still usable with the last good input
    get = fmu.getReal if version == 2 else fmu.getFloat64
    assert all(math.isfinite(x) for x in get([vr[n] for n in STATE_NAMES]))
    # parameters are fixed once running
    with pytest.raises(FMICallException):
        setter(fmu, version)([vr["m11"]], [1000.0])
    with pytest.raises(FMICallException):  # outputs cannot be set
        setter(fmu, version)([vr["x"]], [1.0])
    with pytest.raises(FMICallException):  # negative or non-finite step
        fmu.doStep(0.02, -0.01)
    with pytest.raises(FMICallException):
        fmu.doStep(0.02, math.nan)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_refuses_nan_states(fmus, version):
    import ctypes

    logs: list = []
    fmu, vr = instantiate(fmus[version], version, "me", logs)
    enter_init(fmu, version)
    fmu.exitInitializationMode()
    if version == 2:
        fmu.newDiscreteStates()
    else:
        fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    x = (ctypes.c_double * 10)(*([0.0] * 9 + [math.nan]))
    with pytest.raises(FMICallException):
        fmu.setContinuousStates(x, 10)
    assert any("not finite" in m for _, _, m in logs)
    with pytest.raises(FMICallException):  # wrong number of states
        fmu.setContinuousStates((ctypes.c_double * 3)(), 3)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_pitch_singularity_is_an_error_and_the_state_is_kept(fmus, version):
    with FmuPlant(VehicleParams(), (0, 0, 0, 1.5, 0, 0, 0, 0, 0.5, 0), fmi_version=version,
                  fmu_path=fmus[version]) as plant:
        plant.set_inputs((0.0, 5000.0, 0.0))
        with pytest.raises(FmuError, match="pi/2"):
            for _ in range(1000):
                before = plant.state
                plant.step(0.01)
        assert plant.state == before and abs(before[3]) < math.pi / 2


@pytest.mark.parametrize("version", [2, 3])
def test_fmuplant_reports_bad_inputs_with_the_fmus_message(fmus, version):
    with FmuPlant(VehicleParams(), [0.0] * 10, fmi_version=version, fmu_path=fmus[version]) as plant:
        plant.set_inputs((math.nan, 0.0, 0.0))
        with pytest.raises(FmuError, match="tau_u"):
            plant.step(0.01)
        plant.set_inputs((10.0, 0.0, 0.0))
        assert plant.step(0.01)[5] > 0.0  # recovers


def test_wrong_guid_is_refused(fmus):
    from fmpy.fmi2 import FMU2Slave
    from plant_fmu.plant import load_fmu

    unzipdir, md = load_fmu(fmus[2])
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipdir,
                    modelIdentifier="AUVPlant", instanceName="x")
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate()


@pytest.mark.parametrize("version", [2, 3])
def test_absurd_substep_count_is_refused(fmus, version):
    logs: list = []
    fmu, vr = instantiate(fmus[version], version, "cs", logs)
    setter(fmu, version)([vr["h"]], [1e-13])
    enter_init(fmu, version)
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 0.01)
    assert any("too many sub-steps" in m for _, _, m in logs)
    fmu.freeInstance()
