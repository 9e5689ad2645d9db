"""Issue 11: the current estimate from the navigation pre-filter's kinematics (what the daemon ships).

The integral law of docs/controller-current.md 3.5 learns from the tracking error, so it also takes
up what a transient or a model error leaves (the paper settles 3.6 s sooner with it on, no current);
the pre-filter's ``beta`` (3.6) sees only what the kinematics from the water-relative velocity miss.
"""

import math

import pytest

from autopilot.core.controller import AdaptiveController, ControllerGains
from autopilot.core.params import VehicleParams
from autopilot.sim.harness import run_scenario
from autopilot.sim.ocean import Current

P = VehicleParams()
DAEMON = ControllerGains(nav_filter_bw=4.0, current_gain_filtered=0.0)


def test_without_a_current_the_paper_settles_as_with_compensation_off():
    off = run_scenario("paper", duration=70.0, record_estimates=False, actuator_limits=True).summary
    on = run_scenario("paper", duration=70.0, record_estimates=False, actuator_limits=True,
                      current_compensation=True, gains=DAEMON).summary
    assert abs(on["settle_time_0p1m_s"] - off["settle_time_0p1m_s"]) <= 2.0
    assert abs(on["settle_time_1m_s"] - off["settle_time_1m_s"]) <= 2.0
    assert on["current_estimate_max_mps"] < 0.05  # nothing fictitious learned from the 100 m approach


@pytest.fixture(scope="module")
def cross_runs():
    return {g: run_scenario("line", duration=80.0, current=Current(0.3, 90.0), actuator_limits=True,
                            current_compensation=True, record_estimates=False, gains=gains)
            for g, gains in (("daemon", DAEMON), ("integral", ControllerGains()))}


def test_the_kinematic_estimate_learns_the_current_at_once(cross_runs):
    dae, integral = cross_runs["daemon"], cross_runs["integral"]
    assert dae.summary["steady_error_m"] < 0.05
    assert dae.summary["current_estimate_ned_mps"] == pytest.approx([0.0, 0.3, 0.0], abs=0.01)
    # learned within seconds, where the integral law takes tens of seconds
    t_dae = next(t for t, c in zip(dae.t, dae.current_estimates) if abs(c[1] - 0.3) < 0.03)
    t_int = next(t for t, c in zip(integral.t, integral.current_estimates) if abs(c[1] - 0.3) < 0.03)
    assert t_dae < 5.0 < 4.0 * t_dae < t_int


def test_the_integral_part_keeps_its_own_gain_with_the_filter():
    on = AdaptiveController(P, ControllerGains(nav_filter_bw=4.0, current_gain=0.05), current_compensation=True)
    off = AdaptiveController(P, ControllerGains(current_gain=0.05), current_compensation=True)
    assert on._current_gain() == 0.0 and off._current_gain() == 0.05
    from autopilot.daemon.config import load_config

    g = load_config().gains  # what the daemon ships
    assert g.nav_filter_bw > 0.0 and g.current_gain_filtered == 0.0 and g.current_gain == ControllerGains().current_gain


def test_the_estimate_is_the_filters_beta_plus_the_integral_part():
    res = run_scenario("line", duration=30.0, current=Current(0.2, 0.0), current_compensation=True,
                       record_estimates=False, gains=ControllerGains(nav_filter_bw=4.0, current_gain_filtered=0.05,
                                                             current_max_mps=0.15))
    norms = [math.hypot(*c) for c in res.current_estimates]
    assert max(norms) <= 0.15 + 1e-12  # the sum is projected to the ball
    assert max(norms) > 0.149
