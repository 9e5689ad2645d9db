"""The true plant's fins, servos, stall, propeller limit and buoyancy: Python plant and plant FMU alike."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.core.dynamics import PythonPlant, derivatives, fin_moments
from autopilot.core.params import ConfigError
from autopilot.core.plant_actuators import PlantActuators
from autopilot.vehicle_files import load_vehicle
from plant_fmu import build
from plant_fmu.plant import FmuPlant, ThrusterDynamics
from plant_fmu.testing import instantiate

REMUS = load_vehicle("remus100")
S0 = (0.0, 0.0, 10.0, 0.02, 0.1, 1.5, 0.02, -0.01, 0.01, 0.02)
ELEVATORS, RUDDERS = (2, 3), (0, 1)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    cache = tmp_path_factory.getbasetemp() / "fmu-cache"
    return {v: build.cached_fmu(v, cache=cache) for v in (2, 3)}


def excite(t: float, s) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """Fin commands that swing the fins through their travel and past stall, and pitch and yaw
    moments that hold the open-loop unstable hull (its Munk moment) bounded."""
    th, v, w, q, r = s[3], s[6], s[7], s[8], s[9]
    tau = (6.0 + 3.0 * math.sin(0.2 * t), -40.0 * th - 20.0 * q - 60.0 * w, -20.0 * r + 60.0 * v)
    elev, rud = 0.3 * math.sin(0.7 * t), 0.3 * math.sin(0.5 * t + 1.0)  # beyond the 15 deg travel at the peaks
    return tau, (rud, rud * 0.9, elev, elev * 1.1)


def pair(actuators, thrusters=None, version=2, fmu_path=None):
    tc, rates = (0.0, (0.0, 0.0, 0.0)) if thrusters is None else (thrusters.time_constant_s, thrusters.rate_limit)
    py = PythonPlant(REMUS.plant, S0, thruster_time_constant=tc, thruster_rate_limit=rates, actuators=actuators)
    fmu = FmuPlant(REMUS.plant, S0, fmi_version=version, fmu_path=fmu_path, thrusters=thrusters, actuators=actuators)
    return py, fmu


def fly(plants, seconds, dt=0.01, current=(0.1, -0.05, 0.0)):
    worst = 0.0
    for _ in range(int(round(seconds / dt))):
        ref = plants[0]
        tau, cmd = excite(ref.time, ref.state)
        for p in plants:
            p.set_inputs(tau, current, cmd)
            p.step(dt)
        worst = max(worst, max(abs(a - b) for a, b in zip(plants[0].state, plants[1].state)),
                    max(abs(a - b) for a, b in zip(plants[0].fin_angles, plants[1].fin_angles)))
    return worst


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_equals_the_python_plant_with_fins_stall_servos_propeller_and_buoyancy(fmus, version):
    td = ThrusterDynamics(0.05, (5.0, 0.0, 0.0))  # a lag the stabilising moments survive
    act = replace(REMUS.plant_actuators, net_buoyancy_n=3.3, thrust_max_n=7.5)  # the file's are 0, 10 N
    py, fmu = pair(act, td, version, fmus[version])
    try:
        worst = fly((py, fmu), 60.0)
        assert worst <= 1e-9, worst
        # not a trivial run: the fins hit their travel, the vehicle turned and moved
        assert max(abs(a) for a in fmu.fin_angles) <= 0.2618 + 1e-15
        assert math.dist(py.state[:3], S0[:3]) > 30.0 and abs(py.state[4] - S0[4]) > 0.1
    finally:
        fmu.close()


def test_fmu_reports_the_fin_angles_and_takes_the_fin_commands_it_declares(fmus):
    fmu, vr = instantiate(fmus[2], 2)
    names = [f"fin{k}_{n}" for k in range(1, 5) for n in ("cmd", "angle", "area", "lift_slope", "max_angle")]
    assert all(n in vr for n in names + ["rho", "fin_stall_angle", "fin_rate_limit", "thrust_max_u", "net_buoyancy"])
    fmu.freeInstance()


def test_the_servo_lag_is_the_exact_first_order_response_and_the_travel_clips():
    act = replace(REMUS.plant_actuators, servo_rate_limit_radps=0.0)
    p = PythonPlant(REMUS.plant, S0, actuators=act)
    for _ in range(100):  # 1 s: 10 time constants of 0.1 s
        p.set_inputs((0.0, 0.0, 0.0), fin_cmd=(0.1, -0.1, 1.0, -1.0))
        p.step(0.01)
    gain = 1.0 - math.exp(-10.0)
    assert p.fin_angles[:2] == pytest.approx((0.1 * gain, -0.1 * gain), rel=1e-12)
    assert p.fin_angles[2:] == pytest.approx((0.2618 * gain, -0.2618 * gain), rel=1e-12)  # the travel


def test_the_servo_rate_limit_bounds_every_step():
    p = PythonPlant(REMUS.plant, S0, actuators=replace(REMUS.plant_actuators, servo_time_constant_s=0.0))
    p.set_inputs((0.0, 0.0, 0.0), fin_cmd=(0.2, 0.2, -0.2, 0.0))
    p.step(0.1)
    assert p.fin_angles == pytest.approx((0.052, 0.052, -0.052, 0.0), rel=1e-12)  # 0.52 rad/s x 0.1 s


def lift_per_rad(act, delta, u=1.5):
    s = (0.0, 0.0, 10.0, 0.0, 0.0, u, 0.0, 0.0, 0.0, 0.0)
    m, _ = fin_moments(s, act, (0.0, 0.0, delta, delta))
    return m / delta


def test_stall_lift_falls_past_the_stall_angle_and_is_linear_below_it():
    act = REMUS.plant_actuators
    linear = replace(act, stall_angle_rad=0.0)
    assert lift_per_rad(act, 0.02) == pytest.approx(lift_per_rad(linear, 0.02), rel=1e-6)
    assert lift_per_rad(act, 0.1) == pytest.approx(lift_per_rad(linear, 0.1), rel=1e-3)
    s = (0.0, 0.0, 10.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0)
    moments = [abs(fin_moments(s, act, (0.0, 0.0, d, d))[0]) for d in (0.15, 0.17, 0.19, 0.25)]
    assert moments[2] < 0.7 * moments[0] and moments[1] < moments[0]  # the lift falls past the stall angle
    # the flat plate beyond: C_N90 sin cos / C_La of the linear lift per radian
    flat = act.normal_coefficient / 1.407 * math.sin(0.25) * math.cos(0.25)
    assert moments[3] == pytest.approx(abs(lift_per_rad(linear, 1.0)) * flat, rel=1e-3)


def test_stall_is_judged_on_the_effective_angle():
    """A pitch rate turns the elevators' flow: the same deflection stalls one way, not the other."""
    act = REMUS.plant_actuators
    s = (0.0, 0.0, 10.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.15, 0.0)  # q: flow angle -x q / u = 0.064 rad at the fins
    up, _ = fin_moments(s, act, (0.0, 0.0, 0.15, 0.15))
    down, _ = fin_moments(s, act, (0.0, 0.0, -0.15, -0.15))
    assert abs(up) > 1.1 * abs(down) or abs(down) > 1.1 * abs(up)


def test_the_propeller_limit_and_the_buoyancy():
    act = REMUS.plant_actuators
    p = PythonPlant(REMUS.plant, (0.0,) * 10, actuators=replace(act, net_buoyancy_n=0.0))
    for _ in range(200):
        p.set_inputs((100.0, 0.0, 0.0))
        p.step(0.01)
    assert p.forces[0] == 10.0  # the propeller's limit
    # from rest, the surge speed of a 10 N push against d11
    m11, d11 = REMUS.plant.m11, REMUS.plant.d11
    assert p.state[5] == pytest.approx(10.0 / d11 * (1 - math.exp(-2.0 * d11 / m11)), rel=1e-9)
    # at rest, level: the heave acceleration is B - W alone, upwards
    d = derivatives((0.0,) * 10, 0.0, 0.0, 0.0, REMUS.plant, actuators=replace(act, net_buoyancy_n=3.3))
    assert d[7] == pytest.approx(-3.3 / REMUS.plant.m33, rel=1e-12) and d[5] == 0.0


def test_bad_plant_actuators_name_the_key():
    with pytest.raises(ConfigError, match=r"pa\.fins\[0\]\.area_m2: must be > 0"):
        PlantActuators.from_dict({"fins": [{"name": "a", "x_m": -1, "lift_direction": [0, 1, 0], "area_m2": 0,
                                            "lift_slope_per_rad": 1, "max_angle_rad": 0.2}]}, "pa")
    with pytest.raises(ConfigError, match=r"pa\.fins\[0\]\.lift_direction: must lie in the y-z plane"):
        PlantActuators.from_dict({"fins": [{"name": "a", "x_m": -1, "lift_direction": [1, 0, 0], "area_m2": 1,
                                            "lift_slope_per_rad": 1, "max_angle_rad": 0.2}]}, "pa")
    with pytest.raises(ConfigError, match=r"pa\.stall_sharpness_per_rad: must be <= 200"):
        PlantActuators.from_dict({"stall_sharpness_per_rad": 500}, "pa")
    with pytest.raises(ValueError, match="fin_cmd"):
        PythonPlant(REMUS.plant, S0, actuators=REMUS.plant_actuators).set_inputs((0, 0, 0), fin_cmd=(0.1,))


def test_no_actuators_is_the_plant_of_before_bit_for_bit():
    taus = [(800.0 * math.sin(0.1 * k), 300.0 * math.cos(0.07 * k), -500.0 + 10.0 * k) for k in range(100)]
    from autopilot.core.params import VehicleParams

    a, b = PythonPlant(VehicleParams(), S0), PythonPlant(VehicleParams(), S0, actuators=PlantActuators())
    for tau in taus:
        for p in (a, b):
            p.set_inputs(tau)
            p.step(0.01)
    assert a.state == b.state and b.actuators is None
    assert np.array_equal(derivatives(S0, 1.0, 2.0, 3.0, VehicleParams()),
                          derivatives(S0, 1.0, 2.0, 3.0, VehicleParams(), actuators=PlantActuators()))
