"""Thruster dynamics in the Python plant: the FMU's first-order lag and rate limit, as options."""

import math

import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import VehicleParams
from autopilot.sim.harness import run_scenario
from plant_fmu.plant import FmuPlant, ThrusterDynamics

STATE0 = (0.0, 0.0, 10.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
#: commands that swing beyond any rate limit below, so both the lag and the limit act
TAUS = [(3000.0 * math.sin(0.05 * k), 1500.0 * math.cos(0.03 * k), -2000.0 + 40.0 * k) for k in range(300)]


def fly_both(td: ThrusterDynamics):
    fmu = FmuPlant(VehicleParams(), STATE0, thrusters=td)
    py = PythonPlant(VehicleParams(), STATE0, thruster_time_constant=td.time_constant_s,
                     thruster_rate_limit=td.rate_limit)
    worst_state = worst_force = 0.0
    for tau in TAUS:
        for p in (fmu, py):
            p.set_inputs(tau, (0.1, -0.2, 0.0))
            p.step(0.01)
        worst_state = max(worst_state, max(abs(a - b) for a, b in zip(fmu.state, py.state)))
        worst_force = max(worst_force, max(abs(a - b) for a, b in zip(fmu.thrust_forces(), py.forces)))
    fmu.close()
    return worst_state, worst_force, py


@pytest.mark.parametrize("td", [ThrusterDynamics(0.3), ThrusterDynamics(rate_limit=(5000.0, 2000.0, 1000.0)),
                                ThrusterDynamics(0.2, (8000.0, 3000.0, 1500.0))], ids=["lag", "rate", "both"])
def test_python_plant_and_fmu_agree_with_thruster_dynamics(td):
    worst_state, worst_force, py = fly_both(td)
    assert worst_state < 1e-9
    assert worst_force < 1e-9
    assert py.forces != TAUS[-1]  # the dynamics acted: the forces lag the last command


def test_the_python_lag_is_the_exact_step_response():
    p = PythonPlant(VehicleParams(), STATE0, thruster_time_constant=0.5)
    for _ in range(100):
        p.set_inputs((1000.0, -400.0, 200.0))
        p.step(0.01)
    gain = 1.0 - math.exp(-2.0)
    assert p.forces == pytest.approx((1000.0 * gain, -400.0 * gain, 200.0 * gain), rel=1e-12)


def test_zero_thruster_dynamics_is_the_plant_of_before_bit_for_bit():
    plain = PythonPlant(VehicleParams(), STATE0)
    zero = PythonPlant(VehicleParams(), STATE0, thruster_time_constant=0.0, thruster_rate_limit=(0.0, 0.0, 0.0))
    for tau in TAUS:
        for p in (plain, zero):
            p.set_inputs(tau)
            p.step(0.01)
    assert plain.state == zero.state
    assert not zero.has_thruster_dynamics and zero.forces == TAUS[-1]


def test_bad_python_thruster_parameters_are_refused():
    with pytest.raises(ValueError, match="thruster dynamics"):
        PythonPlant(VehicleParams(), STATE0, thruster_time_constant=-0.1)
    with pytest.raises(ValueError, match="thruster dynamics"):
        PythonPlant(VehicleParams(), STATE0, thruster_rate_limit=(1.0, math.nan, 0.0))


def test_harness_python_plant_flies_the_fmu_thrusters():
    td = ThrusterDynamics(0.5, (2000.0, 1000.0, 2000.0))
    py = run_scenario("paper", plant="python", duration=3.0, record_estimates=False, thrusters=td)
    fmu = run_scenario("paper", plant="fmu", duration=3.0, record_estimates=False, thrusters=td)
    plain = run_scenario("paper", plant="python", duration=3.0, record_estimates=False)
    assert math.dist(py.states[-1][:3], fmu.states[-1][:3]) < 1e-8
    assert math.dist(py.states[-1][:3], plain.states[-1][:3]) > 0.05
    assert py.summary["thruster_dynamics"] == fmu.summary["thruster_dynamics"]
