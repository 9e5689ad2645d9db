"""The controller in a real ocean, closed loop (short runs): current compensation, actuator-aware
control and anti-windup, the robust modifications and the navigation pre-filter.

The full tables (8 directions, 3 scenarios, the 30-minute noise run) are ``auv-bench ocean``.
"""

import json
import math

import pytest

from autopilot.core.allocation import default_layout
from autopilot.core.controller import AdaptiveController, ControllerGains, ReferenceSample
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.sim.harness import run_scenario
from autopilot.sim.navigation_errors import from_choice
from autopilot.sim.ocean import Current
from autopilot.sim.scenarios import get_scenario

P = VehicleParams()
CROSS = Current(0.3, 90.0)  # line runs north: this current is across the track


def test_paper_with_compensation_off_reproduces_the_paper_figures():
    """Spec H / README, part 2: 43.6 s, 55.0 s, 9337 N. With the actuator limits on, the aware
    controller flies exactly what the unaware one does (the paper's demand fits the actuators)."""
    s = run_scenario("paper", duration=70.0, record_estimates=False, current_compensation=False).summary
    assert not s["current_compensation"]
    assert round(s["settle_time_1m_s"], 1) == 43.6
    assert round(s["settle_time_0p1m_s"], 1) == 55.0
    assert round(s["peak_tau_u_N"]) == 9337
    aware = run_scenario("paper", duration=30.0, record_estimates=False, actuator_limits=True)
    unaware = run_scenario("paper", duration=30.0, record_estimates=False, actuator_limits=True, actuator_aware=False)
    assert aware.summary["actuator_aware"] and aware.summary["adaptation_frozen_steps"] == 0
    assert aware.states == unaware.states


@pytest.fixture(scope="module")
def cross_current_runs():
    return {comp: run_scenario("line", duration=100.0, current=CROSS, actuator_limits=True, current_compensation=comp,
                               record_estimates=False) for comp in (False, True)}


def test_compensation_removes_the_cross_current_error(cross_current_runs):
    off, on = cross_current_runs[False].summary, cross_current_runs[True].summary
    assert off["steady_error_m"] > 0.2  # the paper's law: a standing offset of ~W by / (d1 ud)
    assert on["steady_error_m"] < 0.05
    assert on["current_estimate_ned_mps"] == pytest.approx([0.0, 0.3, 0.0], abs=0.02)
    assert on["current_estimate_max_mps"] <= ControllerGains().current_max_mps


def test_current_estimate_is_projected_to_its_ball():
    res = run_scenario("line", duration=60.0, current=CROSS, current_compensation=True, record_estimates=False,
                       gains=ControllerGains(current_max_mps=0.2))
    norms = [math.sqrt(sum(c * c for c in v)) for v in res.current_estimates]
    assert max(norms) <= 0.2 + 1e-12
    assert max(norms) > 0.19  # it did push against the bound
    assert res.summary["steady_error_m"] > 0.05  # 0.1 m/s of the current is left uncompensated


def test_estimates_at_twice_the_truth_stay_within_the_actuators():
    limited = run_scenario("line", duration=60.0, estimate_factor=2.0, actuator_limits=True, record_estimates=False)
    cap = default_layout().capacity()
    for axis in range(3):
        assert max(abs(t[axis]) for t in limited.applied) <= cap[axis] * (1 + 1e-9)
    assert limited.saturated_steps > 0 and limited.summary["adaptation_frozen_steps"] > 0
    assert limited.summary["settle_time_0p1m_s"] is not None and limited.summary["settle_time_0p1m_s"] < 50.0
    unaware = run_scenario("line", duration=5.0, estimate_factor=2.0, actuator_limits=True, actuator_aware=False,
                           record_estimates=False)
    assert unaware.summary["adaptation_frozen_steps"] == 0 and unaware.saturated_steps > 0


def _paper_start():
    sc = get_scenario("paper")
    return sc.vehicle_initial_state, sc.make_reference().sample()


def test_no_adaptation_while_the_allocation_saturates():
    state, ref = _paper_start()
    aware = AdaptiveController(P, estimate_factor=2.0, actuators=default_layout())
    plain = AdaptiveController(P, estimate_factor=2.0)
    before = aware.estimates()
    out = aware.step(state, ref, 0.01)
    plain.step(state, ref, 0.01)
    assert abs(out.tau_r) > default_layout().capacity()[2]  # the demand is beyond the yaw capacity
    assert aware.estimates()["yaw"] == before["yaw"]  # frozen
    assert plain.estimates()["yaw"] != before["yaw"]
    assert aware.frozen_steps == 1


def test_feedback_levels_follow_the_capacity():
    layout = default_layout()
    assert AdaptiveController(P, estimate_factor=0.4, actuators=layout).feedback_levels == (1.0, 1.0, 1.0)
    ctrl = AdaptiveController(P, estimate_factor=2.0, actuators=layout)
    ku, kq, kr = ctrl.feedback_levels
    g = ctrl.gains
    assert kq < 1.0 and kr < 1.0
    assert ctrl.pitch.theta_hat[0] * g.rho_q * kq == pytest.approx(layout.capacity()[1])
    assert ctrl.yaw.theta_hat[0] * g.rho_r * kr == pytest.approx(layout.capacity()[2])


def test_dead_zone_stops_adaptation_inside_it():
    state, ref = _paper_start()
    wide = AdaptiveController(P, ControllerGains(adapt_deadzone=1.0))  # |tanh| < 1: never adapts
    before = wide.estimates()
    for _ in range(5):
        wide.step(state, ref, 0.01)
    assert wide.estimates() == before
    narrow = AdaptiveController(P, ControllerGains(adapt_deadzone=0.01))
    narrow.step(state, ref, 0.01)
    assert narrow.estimates() != before


def test_leakage_pulls_towards_the_nominal_values():
    state, ref = _paper_start()
    ctrl = AdaptiveController(P, ControllerGains(gamma_a=0.0, adapt_leakage=0.5), estimate_factor=0.4)
    ctrl.step(state, ref, 0.1)
    # no gradient (gamma_a = 0): theta <- theta - 0.1 * 0.5 * (theta - theta_nominal) = 0.43 theta_nominal
    assert ctrl.estimate_ratios() == pytest.approx([0.43] * 22)


@pytest.fixture(scope="module")
def noise_runs():
    def run(nav, bw):
        return run_scenario("line", duration=60.0, actuator_limits=True, record_estimates=False,
                            nav_errors=from_choice(nav, 3), gains=ControllerGains(nav_filter_bw=bw)).summary
    return {"clean": run("off", 0.0), "noisy": run("default", 0.0), "filtered": run("default", 4.0)}


def test_nav_filter_keeps_the_command_change_near_the_noise_free_run(noise_runs):
    clean, noisy, filtered = noise_runs["clean"], noise_runs["noisy"], noise_runs["filtered"]
    for axis in ("tau_u", "tau_q", "tau_r"):
        ref = clean["command_rms_change"][axis]
        assert filtered["command_rms_change"][axis] <= 3.0 * ref
    assert noisy["command_rms_change"]["tau_q"] > 3.0 * clean["command_rms_change"]["tau_q"]  # without it: far more
    assert filtered["steady_error_m"] < 0.1


def test_controller_options_validated():
    with pytest.raises(ConfigError, match="current_max_mps"):
        ControllerGains(current_max_mps=0.0)
    with pytest.raises(ConfigError, match="nav_filter_bw"):
        ControllerGains(nav_filter_bw=-1.0)
    from autopilot.daemon.config import load_config

    assert load_config(overrides={"controller.current_compensation": True}).current_compensation is True
    with pytest.raises(ConfigError, match="controller.current_compensation"):
        load_config(overrides={"controller.current_compensation": "yes"})


def test_auv_sim_current_compensation_flag(tmp_path):
    from autopilot.sim.cli import main

    rc = main(["run", "--scenario", "line", "--plant", "python", "--duration", "3", "--no-plot",
               "--current", "0.3@90", "--current-compensation", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["current_compensation"] is True and s["actuator_aware"] is True
    assert s["current_estimate_max_mps"] > 0.0


def test_the_compensated_step_takes_the_reference_sample_and_answers_in_body_frame_errors():
    # the controller's public step (what the daemon and the harness call), with compensation on and
    # off, from a pose turned in yaw and pitch: its error terms are the position error in the body
    # frame, e = (Rz(psi) Ry(theta))^T (p - pd), built here independently with numpy
    import numpy as np

    _, ref = _paper_start()
    assert isinstance(ref, ReferenceSample)
    state = (30.0, 90.0, 10.0, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0, 0.0)
    th, ps = state[3], state[4]
    rz = np.array([[np.cos(ps), -np.sin(ps), 0], [np.sin(ps), np.cos(ps), 0], [0, 0, 1]])
    ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    expected = (rz @ ry).T @ (np.array(state[:3]) - np.array(ref.sd[:3]))
    outs = [AdaptiveController(P, current_compensation=on).step(state, ref, 0.01) for on in (True, False)]
    for out in outs:
        assert (out.errors.xe, out.errors.ye, out.errors.ze) == pytest.approx(tuple(expected), abs=1e-9)
    # no current estimated yet: the compensated law asks what the paper's does, to 0.1 %
    on, off = outs
    for axis in ("tau_u", "tau_q", "tau_r"):
        assert getattr(on, axis) == pytest.approx(getattr(off, axis), rel=1e-3), axis
