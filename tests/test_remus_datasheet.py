"""The REMUS 100 plant against the datasheet's non-simulated values, computed here by hand from the
document's raw numbers (Prestero 2001 as transcribed; /work docs: docs/vehicles/remus100.md), not
from the vehicle file's derived values: the fin moment per radian at 1.0 and 1.5 m/s, the steady
speed at the nominal thrust and the Munk coefficient. The python plant and the plant FMU (model
exchange: its derivatives) are both asked."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from autopilot.core.dynamics import PythonPlant, derivatives
from autopilot.core.params import STATE_NAMES
from autopilot.vehicle_files import load_vehicle
from plant_fmu import build
from plant_fmu.testing import instantiate

# Prestero's raw numbers (Tables A.4, C.5, C.9, C.10 as transcribed)
MASS_KG = 30.48
X_UDOT, Z_WDOT = -0.93, -35.5  # added mass [kg]
X_UU = -1.62  # axial drag X_u|u| [kg/m]
X_PROP = 3.86  # fixed propeller thrust [N]
M_UUDS = -6.15  # elevator pair moment per rad and (m/s)^2 [kg/rad]
N_UUDR = -6.15  # rudder pair
DELTA = 0.01  # a small deflection [rad]: well inside the linear lift

REMUS = load_vehicle("remus100")
RUDDERS, ELEVATORS = (1.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return build.cached_fmu(2, cache=tmp_path_factory.getbasetemp() / "fmu-cache")


def fmu_derivatives(path, state, fin_angles):
    """The plant FMU's state derivatives (model exchange) at ``state`` with the fins commanded."""
    m, vr = instantiate(path, 2, "me")
    try:
        values = {**REMUS.plant.to_dict(), **REMUS.plant_actuators.fmu_values(),
                  **{n + "0": v for n, v in zip(STATE_NAMES, state)},
                  **{f"fin{k}_cmd": a for k, a in enumerate(fin_angles, start=1)}}
        m.setReal([vr[n] for n in values], list(values.values()))
        m.enterInitializationMode()
        m.exitInitializationMode()
        return m.getReal([vr[f"der({n})"] for n in STATE_NAMES])
    finally:
        m.terminate()
        m.freeInstance()


def at(u, v=0.0, w=0.0):
    return (0.0, 0.0, 10.0, 0.0, 0.0, u, v, w, 0.0, 0.0)


@pytest.mark.parametrize("speed, expected", [(1.0, 6.15), (1.5, 13.84)])
def test_fin_moment_per_radian(fmu, speed, expected):
    """Per plane, M_uuds U^2: 6.15 N m/rad at 1.0 m/s, 13.84 at 1.5 m/s (the document's table)."""
    assert abs(M_UUDS) * speed ** 2 == pytest.approx(expected, abs=0.005)
    act, p = REMUS.plant_actuators, REMUS.plant
    for derive in (lambda s, a: derivatives(s, 0.0, 0.0, 0.0, p, actuators=act, fin_angles=a),
                   lambda s, a: fmu_derivatives(fmu, s, a)):
        elevators = derive(at(speed), [DELTA * e for e in ELEVATORS])
        rudders = derive(at(speed), [DELTA * r for r in RUDDERS])
        pitch_per_rad = p.m55 * elevators[8] / DELTA
        yaw_per_rad = p.m66 * rudders[9] / DELTA
        # Prestero's signs: a positive elevator pitches nose down, a positive rudder yaws to port
        assert pitch_per_rad == pytest.approx(M_UUDS * speed ** 2, rel=1e-3)
        assert yaw_per_rad == pytest.approx(N_UUDR * speed ** 2, rel=1e-3)
        assert elevators[9] == 0.0 and rudders[8] == 0.0  # each pair moves its own axis only


def test_steady_speed_at_the_nominal_thrust():
    """X_prop = 3.86 N against X_u|u| = -1.62 kg/m: u0 = sqrt(3.86 / 1.62) = 1.544 m/s."""
    u0 = math.sqrt(X_PROP / -X_UU)
    assert u0 == pytest.approx(1.544, abs=5e-4)
    level = replace(REMUS.plant_actuators, net_buoyancy_n=0.0)  # level flight: the surge equation alone
    plant = PythonPlant(REMUS.plant, at(1.0), thruster_time_constant=REMUS.thruster_time_constant_s,
                        actuators=level)
    for _ in range(300):  # 300 s: 24 of the surge time constants m11 / d11
        plant.set_inputs((X_PROP, 0.0, 0.0), fin_cmd=(0.0,) * 4)
        plant.step(1.0)
    assert plant.state[5] == pytest.approx(u0, rel=1e-4)
    assert plant.state[3] == 0.0 and plant.state[4] == 0.0


def test_munk_coefficient(fmu):
    """(m - Z_wdot) - (m - X_udot) = X_udot - Z_wdot = 34.57 kg: the pitch moment per u w and,
    with the opposite sign, the yaw moment per u v."""
    munk = (MASS_KG - Z_WDOT) - (MASS_KG - X_UDOT)
    assert munk == pytest.approx(34.57, abs=1e-9)
    p, no_fins = REMUS.plant, (0.0,) * 4
    u, w, v = 1.5, 0.1, 0.08
    for derive in (lambda s: derivatives(s, 0.0, 0.0, 0.0, p, actuators=REMUS.plant_actuators, fin_angles=no_fins),
                   lambda s: fmu_derivatives(fmu, s, no_fins)):
        pitch = derive(at(u, w=w))
        yaw = derive(at(u, v=v))
        assert p.m55 * pitch[8] / (u * w) == pytest.approx(munk, rel=1e-3)
        assert p.m66 * yaw[9] / (u * v) == pytest.approx(-munk, rel=1e-3)
