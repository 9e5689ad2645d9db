"""Thruster dynamics in the plant FMU: first-order lag and rate limit of the acting forces."""

import math

import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import VehicleParams
from plant_fmu.plant import FmuError, FmuPlant, ThrusterDynamics

STATE0 = (0.0, 0.0, 10.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


def fly(plant, tau, seconds, dt=0.01):
    for _ in range(int(round(seconds / dt))):
        plant.set_inputs(tau)
        plant.step(dt)
    return plant.thrust_forces() if isinstance(plant, FmuPlant) else None


@pytest.mark.parametrize("fmi", [2, 3])
def test_first_order_lag_follows_the_exact_step_response(fmi):
    with FmuPlant(VehicleParams(), STATE0, fmi_version=fmi, thrusters=ThrusterDynamics(0.5)) as p:
        assert p.thrust_forces() == (0.0, 0.0, 0.0)
        f = fly(p, (1000.0, -400.0, 200.0), 1.0)
        gain = 1.0 - math.exp(-2.0)  # 400 sub-steps of 2.5 ms, updated before each: exact at 1 s
        assert f == pytest.approx((1000.0 * gain, -400.0 * gain, 200.0 * gain), rel=1e-12)


@pytest.mark.parametrize("fmi", [2, 3])
def test_rate_limit_per_axis(fmi):
    with FmuPlant(VehicleParams(), STATE0, fmi_version=fmi,
                  thrusters=ThrusterDynamics(rate_limit=(500.0, 100.0, 0.0))) as p:
        f = fly(p, (1000.0, -400.0, 3000.0), 1.0)
        assert f == pytest.approx((500.0, -100.0, 3000.0), rel=1e-12)  # yaw: no limit
        f = fly(p, (1000.0, -400.0, 3000.0), 1.5)
        assert f == pytest.approx((1000.0, -250.0, 3000.0), rel=1e-12)


def test_thruster_dynamics_off_is_the_plant_of_before_bit_for_bit():
    taus = [(800.0 * math.sin(0.1 * k), 300.0 * math.cos(0.07 * k), -500.0 + 10.0 * k) for k in range(200)]
    fmu = FmuPlant(VehicleParams(), STATE0)
    zero = FmuPlant(VehicleParams(), STATE0, thrusters=ThrusterDynamics())
    py = PythonPlant(VehicleParams(), STATE0)
    for tau in taus:
        for p in (fmu, zero, py):
            p.set_inputs(tau)
            p.step(0.01)
    assert fmu.state == zero.state
    assert max(abs(a - b) for a, b in zip(fmu.state, py.state)) < 1e-12
    assert fmu.thrust_forces() == taus[-1]
    fmu.close(), zero.close()


def test_the_lag_slows_the_vehicle_and_catches_up():
    fast = FmuPlant(VehicleParams(), STATE0)
    slow = FmuPlant(VehicleParams(), STATE0, thrusters=ThrusterDynamics(1.0, (2000.0, 1000.0, 1000.0)))
    fly(fast, (3000.0, 0.0, 0.0), 1.0)
    fly(slow, (3000.0, 0.0, 0.0), 1.0)
    assert slow.state[5] < fast.state[5] - 0.5  # about 2.7 m/s gained without the lag, far less with it
    assert fly(slow, (3000.0, 0.0, 0.0), 20.0)[0] == pytest.approx(3000.0, rel=1e-6)
    fast.close(), slow.close()


def test_bad_thruster_parameters_are_refused():
    with pytest.raises(ValueError, match="thruster dynamics"):
        ThrusterDynamics(-1.0)
    with pytest.raises(ValueError, match="thruster dynamics"):
        ThrusterDynamics(rate_limit=(1.0, math.inf, 0.0))
    from fmpy.fmi1 import FMICallException

    with FmuPlant(VehicleParams(), STATE0) as p:
        vr = p._vr
        kept = p._fmu.getReal([vr["thrust_tau_u"], vr["thruster_time_constant"]])
        # the FMU itself refuses (fmi2Error, status 3), not fmpy or a missing name, and keeps the values
        with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
            p._fmu.setReal([vr["thrust_tau_u"]], [5.0])  # the acting forces are outputs: they cannot be set
        with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
            p._fmu.setReal([vr["thruster_time_constant"]], [0.1])  # a parameter: fixed after initialization
        assert p._fmu.getReal([vr["thrust_tau_u"], vr["thruster_time_constant"]]) == kept


def test_fmu_refuses_a_negative_time_constant_at_instantiation():
    bad = ThrusterDynamics.__new__(ThrusterDynamics)  # bypass the Python check: the FMU checks too
    object.__setattr__(bad, "time_constant_s", -0.5)
    object.__setattr__(bad, "rate_limit", (0.0, 0.0, 0.0))
    with pytest.raises(FmuError, match="time constant"):
        FmuPlant(VehicleParams(), STATE0, thrusters=bad)


def test_harness_and_cli_fly_the_thruster_dynamics(tmp_path):
    import json
    import subprocess
    import sys

    from autopilot.sim.harness import run_scenario

    td = ThrusterDynamics(0.5, (2000.0, 1000.0, 2000.0))
    lagged = run_scenario("paper", plant="fmu", duration=5.0, record_estimates=False, thrusters=td)
    plain = run_scenario("paper", plant="fmu", duration=5.0, record_estimates=False)
    assert lagged.summary["thruster_dynamics"] == {"time_constant_s": 0.5, "rate_limit": [2000.0, 1000.0, 2000.0]}
    assert plain.summary["thruster_dynamics"] is None
    assert math.dist(lagged.states[-1][:3], plain.states[-1][:3]) > 0.05
    # the python plant has them too (tests/test_ocean_python_thrusters.py checks that it agrees)
    assert run_scenario("paper", plant="python", duration=1.0, thrusters=td).summary["thruster_dynamics"]
    cli = [sys.executable, "-m", "autopilot.sim.cli", "run", "--scenario", "line", "--duration", "1", "--no-plot"]
    p = subprocess.run(cli + ["--thruster-time-constant", "0.2", "--thruster-rate-limit", "1000,500,500",
                              "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["thruster_dynamics"]["time_constant_s"] == 0.2
    p = subprocess.run(cli + ["--thruster-rate-limit", "1000,500", "--out", str(tmp_path)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "--thruster-rate-limit" in p.stderr
