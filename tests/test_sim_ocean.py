"""The ocean and the vehicle as they are: currents in the plant and the harness, actuator limits."""

import json
import math
import subprocess
import sys

import pytest

from autopilot.core.allocation import default_layout
from autopilot.core.controller import AdaptiveController
from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.sim.harness import command_rms_change, run_scenario, steady_error
from autopilot.sim.ocean import Current
from autopilot.sim.scenarios import SCENARIOS, scenario_from_dict


def make(kind, state0):
    if kind == "python":
        return PythonPlant(VehicleParams(), state0)
    from plant_fmu.plant import FmuPlant

    return FmuPlant(VehicleParams(), state0)


@pytest.mark.parametrize("kind", ["python", "fmu"])
def test_a_vehicle_at_rest_in_the_water_drifts_with_the_current(kind):
    # relative velocity in the hydrodynamic terms: no force acts on a vehicle that moves with the water
    plant = make(kind, (0.0, 0.0, 10.0, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0))
    for _ in range(1000):
        plant.set_inputs((0.0, 0.0, 0.0), (0.3, -0.2, 0.0))
        s = plant.step(0.01)
    assert s[0] == pytest.approx(3.0, abs=1e-9) and s[1] == pytest.approx(-2.0, abs=1e-9)
    assert max(abs(v) for v in s[5:]) < 1e-12 and s[2] == 10.0


@pytest.mark.parametrize("kind", ["python", "fmu"])
def test_thrust_sets_the_speed_through_the_water_whatever_the_current(kind):
    # steady surge through the water is tau_u / d11 (damping sees the relative velocity); over the
    # ground the vehicle makes that plus the current along its heading
    p = VehicleParams()
    plant = make(kind, (0.0,) * 10)
    for _ in range(40000):  # 400 s, about 9 surge time constants m11 / d11
        plant.set_inputs((255.0, 0.0, 0.0), (-0.5, 0.0, 0.0))
        s = plant.step(0.01)
    assert s[5] == pytest.approx(255.0 / p.d11, rel=1e-3)
    x0 = s[0]
    s = plant.step(1.0)
    assert s[0] - x0 == pytest.approx(255.0 / p.d11 - 0.5, rel=1e-3)


def test_current_parse_and_yaml_form():
    c = Current.parse("0.3@90")
    n, e, d = c.ned(12.0)
    assert abs(n) < 1e-15 and e == pytest.approx(0.3) and d == 0.0
    assert Current.parse("0.2").ned(0.0) == (0.2, 0.0, 0.0)
    var = Current.from_dict({"speed_mps": 0.3, "direction_deg": 0,
                             "variation": {"period_s": 600, "speed_amplitude_mps": 0.1, "direction_amplitude_deg": 30}})
    n, e, _ = var.ned(150.0)  # a quarter period: 0.4 m/s toward 30 deg
    assert math.hypot(n, e) == pytest.approx(0.4) and math.degrees(math.atan2(e, n)) == pytest.approx(30.0)
    assert var.ned(600.0) == pytest.approx((0.3, 0.0, 0.0))


@pytest.mark.parametrize("text, needle", [
    ("fast", "SPEED"), ("-0.1@0", "speed_mps"), ("0.3@east", "SPEED"),
])
def test_bad_current_strings_are_refused(text, needle):
    with pytest.raises(ConfigError, match=needle):
        Current.parse(text)


@pytest.mark.parametrize("current, key", [
    ({"speed_mps": 0.3, "variation": {"period_s": 10}}, "current.variation.period_s"),
    ({"speed_mps": 0.1, "variation": {"period_s": 100, "speed_amplitude_mps": 0.2}}, "speed_amplitude_mps"),
    ({"speed_mps": 0.1, "heading": 3}, "current.heading"),
    ({"direction_deg": 3}, "current.speed_mps"),
])
def test_bad_current_in_a_scenario_names_the_key(current, key):
    data = {"reference": {"kind": "commanded", "initial_state": [0] * 10, "speed_mps": 2.0}, "current": current}
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        scenario_from_dict(data)


def test_scenario_current_reaches_the_plant_and_the_summary():
    data = {"reference": {"kind": "commanded", "initial_state": [0, 0, 20, 0, 0, 2, 0, 0, 0, 0], "speed_mps": 2.0},
            "vehicle_initial_state": [0, 0, 20, 0, 0, 2, 0, 0, 0, 0], "duration_s": 60,
            "current": {"speed_mps": 0.3, "direction_deg": 90}}
    sc = scenario_from_dict(data)
    calm = run_scenario(sc, current=Current(), record_estimates=False)
    cross = run_scenario(sc, record_estimates=False)
    assert calm.summary["steady_error_m"] < 0.03  # starts on the reference; only the estimates settle
    assert max(abs(s[1]) for s in calm.states) == 0.0  # no sideways force at all without a current
    # pushed off the track: the paper's controller knows nothing of the current
    assert cross.summary["steady_error_m"] > 10 * calm.summary["steady_error_m"]
    assert max(s[1] for s in cross.states) > 0.3  # east of the track, where the current pushes
    assert cross.summary["current"] == {"speed_mps": 0.3, "direction_deg": 90.0}
    assert calm.summary["current"]["speed_mps"] == 0.0


def test_with_everything_off_the_harness_is_the_paper_loop_bit_for_bit():
    # the loop as it was before currents, limits and nav errors: controller, then plant, zero-order hold
    sc = SCENARIOS["paper"]
    dt, steps = 0.01, 1500
    ctrl = AdaptiveController(sc.nominal, None, "saturated", sc.estimate_factor)
    ref_gen = sc.make_reference(max_step=0.01)
    plant = PythonPlant(sc.plant, sc.vehicle_initial_state)
    ref, state, states, taus = ref_gen.sample(), plant.state, [], []
    for _ in range(steps):
        out = ctrl.step(state, ref, dt)
        states.append(state)
        taus.append((out.tau_u, out.tau_q, out.tau_r))
        plant.set_inputs(taus[-1])
        state = plant.step(dt)
        ref = ref_gen.step(dt)
    res = run_scenario("paper", duration=15.0, record_estimates=False)
    assert res.states == states and res.taus == taus and res.applied == taus
    assert res.summary["actuator_limits"] is False and res.summary["nav_noise"] is None


def test_actuator_limits_keep_every_force_inside_the_capacity():
    cap = default_layout().capacity()
    limited = run_scenario("paper", duration=4.0, estimate_factor=2.0, actuator_limits=True, actuator_aware=False,
                           record_estimates=False)
    free = run_scenario("paper", duration=4.0, estimate_factor=2.0, actuator_aware=False, record_estimates=False)
    # estimates at 2x demand about twice the thrusters' capacity at t = 0 (issue 11)
    assert any(abs(t[0]) > 1.5 * cap[0] for t in free.applied)
    assert limited.summary["actuator_saturated_fraction"] > 0.0 and free.summary["actuator_saturated_fraction"] == 0
    for applied, demanded in zip(limited.applied, limited.taus):
        for a, d, c in zip(applied, demanded, cap):
            assert abs(a) <= c * (1 + 1e-9)
            assert abs(a) <= abs(d) * (1 + 1e-9) + 1e-6  # never more than asked
    assert limited.states != free.states


def test_actuator_limits_inside_the_capacity_change_nothing_but_rounding():
    # the same controller both times (the paper's, not actuator-aware): only the harness's path differs
    on = run_scenario("paper", duration=20.0, actuator_limits=True, actuator_aware=False, record_estimates=False)
    off = run_scenario("paper", duration=20.0, actuator_aware=False, record_estimates=False)
    assert on.summary["actuator_saturated_fraction"] == 0.0
    gap = max(math.dist(a[:3], b[:3]) for a, b in zip(on.states, off.states))
    assert gap < 1e-6


def test_steady_error_and_command_rms_change():
    err = [10.0] * 80 + [1.0] * 10 + [3.0] * 10
    assert steady_error(err) == pytest.approx(2.0)
    assert steady_error([4.0]) == 4.0
    taus = [(0.0, 0.0, 0.0), (3.0, 1.0, 0.0), (3.0, -1.0, 0.0), (7.0, 1.0, 0.0)]
    rms = command_rms_change(taus)
    assert rms["tau_u"] == pytest.approx(math.sqrt((9 + 0 + 16) / 3))
    assert rms["tau_q"] == pytest.approx(math.sqrt((1 + 4 + 4) / 3)) and rms["tau_r"] == 0.0


def auv_sim(*args):
    return subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", *args], capture_output=True, text=True,
                          timeout=120)


def test_cli_current_and_actuator_limits(tmp_path):
    p = auv_sim("--scenario", "line", "--plant", "python", "--duration", "5", "--no-plot", "--current", "0.25@45",
                "--out", str(tmp_path / "a"))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["current"] == {"speed_mps": 0.25, "direction_deg": 45.0} and s["actuator_limits"] is True
    assert {"steady_error_m", "command_rms_change"} <= set(s)
    assert set(s["command_rms_change"]) == {"tau_u", "tau_q", "tau_r"}
    p = auv_sim("--scenario", "line", "--plant", "python", "--duration", "1", "--no-plot", "--actuator-limits", "off",
                "--out", str(tmp_path / "b"))
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["actuator_limits"] is False
    p = auv_sim("--scenario", "line", "--current", "0.3@north", "--out", str(tmp_path / "c"))
    assert p.returncode == 2 and "SPEED" in p.stderr
