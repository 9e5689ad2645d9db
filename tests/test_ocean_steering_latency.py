"""Issue 11, the last misses: steering priority of the actuator-aware controller (no spin-out of
the paper's 10 m/s approach under a large heading error) and the navigation latency compensation.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.core.allocation import default_layout
from autopilot.core.controller import AdaptiveController, ControllerGains, ReferenceSample
from autopilot.core.dynamics import PythonPlant
from autopilot.core.law.step import steering_priority
from autopilot.core.navfilter import extrapolate
from autopilot.core.params import VehicleParams
from autopilot.campaign.fly import fly_chunk
from autopilot.campaign.spec import load_spec
from autopilot.sim.harness import run_scenario
from autopilot.sim.navigation_errors import NavErrorModel, NavigationErrors, SignalErrors
from autopilot.sim.ocean import Current
from autopilot.sim.scenarios import get_scenario

P = VehicleParams()


def heading_errors(res):
    return [abs(math.degrees(math.remainder(s[4] - r[4], math.tau))) for s, r in zip(res.states, res.refs)]


def start_off_heading(deg, **plant_factors):
    sc = get_scenario("paper")
    s0 = list(sc.vehicle_initial_state)
    s0[4] += math.radians(deg)
    plant = replace(sc.plant, **{k: getattr(sc.plant, k) * f for k, f in plant_factors.items()})
    return replace(sc, vehicle_initial_state=tuple(s0), plant=plant)


@pytest.mark.parametrize("deg, factor, plant, current", [
    (45.0, 1.0, {}, (0.0, 0.0)),
    # campaign `default` run 0 (the 446 m divergence): 21 deg off, estimates 1.28x, a plant 11 % lighter in surge
    (21.2, 1.28, {"m11": 0.887, "m55": 0.962, "m66": 1.047, "d11": 1.038, "d66": 1.058}, (0.153, 84.7)),
], ids=["45deg", "campaign-run-0"])
def test_aware_controller_does_not_spin_out_of_a_large_heading_error(deg, factor, plant, current):
    """Before: the yaw axis saturated at 9 m/s against the Munk moment of the sideslip and the vehicle
    spun round (heading error 376 and 520 deg within 10 s, then never converged)."""
    res = run_scenario(start_off_heading(deg, **plant), duration=10.0, estimate_factor=factor, actuator_limits=True,
                       current=Current(*current), record_estimates=False)
    assert max(heading_errors(res)) <= deg + 1.0  # it turns onto the track, never past it by more
    assert res.summary["max_pitch_rad"] < 0.3


def test_steering_priority_brakes_only_a_saturated_axis_losing_to_the_munk_moment():
    ctrl = AdaptiveController(P, actuators=default_layout())
    sd = (0.0, 0.0, 10.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 0.0)
    ref = ReferenceSample(sd, (9.0,) + (0.0,) * 9)
    sliding = (0.0, 0.0, 10.0, 0.0, 1.0, 9.0, 4.0, 0.0, 0.0, -2.5)  # 9 m/s, 4 m/s sideslip, spinning
    out, _ = ctrl.evaluate(sliding, ref)
    assert abs(out.tau_r) > ctrl.capacity[2]  # the yaw demand is beyond the axis
    row, nominal = ctrl.gains_row, ctrl._nominal
    braked, did = steering_priority(out.tau_u, out.tau_q, out.tau_r, np.array(sliding), row, nominal)
    assert did and braked < 0.0
    # the same demand with no sideslip: the Munk moment is nothing, no brake
    no_slip = np.array(sliding[:6] + (0.0,) + sliding[7:])
    assert steering_priority(out.tau_u, out.tau_q, out.tau_r, no_slip, row, nominal) == (out.tau_u, False)
    ctrl.step(sliding, ref, 0.01)
    assert ctrl.steering_priority_steps == 1 and ctrl.frozen_steps == 1  # the surge estimates did not adapt


def test_a_munk_moment_beyond_twice_its_share_brakes_an_unsaturated_axis_too():
    """Between its share and twice it, only a saturated axis brakes; beyond, any (the old gate, on the
    saturation alone, never braked an axis within capacity)."""
    ctrl = AdaptiveController(P, actuators=default_layout())
    row, nominal = ctrl.gains_row, ctrl._nominal
    cap_r, share = ctrl.capacity[2], ctrl.gains.steering_share
    u = 8.0
    within = 0.5 * cap_r  # a yaw demand the axis can make

    def sliding(munk_over_share):  # the sideslip whose Munk moment is this many times share * capacity
        v = munk_over_share * share * cap_r / abs((P.m11 - P.m22) * u)
        return np.array((0.0, 0.0, 10.0, 0.0, 0.0, u, v, 0.0, 0.0, 0.0))

    assert steering_priority(5000.0, 0.0, within, sliding(1.5), row, nominal) == (5000.0, False)
    braked, did = steering_priority(5000.0, 0.0, within, sliding(2.2), row, nominal)
    assert did and braked < 0.0
    # the brake is towards the speed at which the Munk moment is its share: u / excess
    assert braked == pytest.approx(-P.m11 * ctrl.gains.rho_u * (u - u / 2.2))


def test_robustness_run_5640_no_longer_holds_a_surge_relay():
    """Issue 19's study, run 5640: diving to a reference 40 m down, the pitch axis saturated against
    the Munk moment; the brake let go whenever the demand came back within capacity and the surge
    slammed between +-12 kN at ~1 Hz for 70 s: it ended 101 m behind (0.8 m/s of d0: 117 m steady)."""
    spec = load_spec("autopilot/campaign/examples/robustness_shipped_10k.yaml")
    row = fly_chunk(spec, [5640])[0]
    assert not row["failure"]
    assert row["final_position_error_m"] < 10.0


def test_paper_flies_the_same_with_or_without_steering_priority():
    """Nothing saturates in the paper scenario: the aware controller is the paper's law there."""
    a = run_scenario("paper", duration=20.0, record_estimates=False, actuator_limits=True)
    b = run_scenario("paper", duration=20.0, record_estimates=False, actuator_limits=True,
                     gains=ControllerGains(steering_share=1.0))
    assert a.states == b.states


def delay_only(seconds):
    return NavigationErrors(NavErrorModel(tuple(SignalErrors(delay_s=seconds) for _ in range(10)), "delay"), 1)


def test_latency_compensation_removes_the_along_track_lag():
    """A 10 ms old navigation solution at the paper's 6-7 m/s leaves ~5 cm of tracking error; told the
    latency, the controller moves the solution forward and the error is the paper's again."""
    kw = dict(duration=90.0, record_estimates=False, actuator_limits=True, nav_errors=None)
    lagged = run_scenario("paper", **{**kw, "nav_errors": delay_only(0.01)}).summary
    fixed = run_scenario("paper", **{**kw, "nav_errors": delay_only(0.01)},
                         gains=ControllerGains(nav_latency_s=0.01)).summary
    assert lagged["steady_error_m"] > 0.03
    assert fixed["steady_error_m"] < 0.3 * lagged["steady_error_m"]


def test_extrapolate_predicts_the_plant_a_latency_ahead():
    s0 = (1.0, 2.0, 10.0, 0.05, 0.3, 6.0, 0.4, -0.1, 0.01, -0.2)
    tau, current = (800.0, 200.0, -500.0), (0.1, -0.2, 0.0)
    plant = PythonPlant(P, s0)
    plant.set_inputs(tau, current)
    truth = plant.step(0.01)
    guess = extrapolate(s0, tau, P, 0.01, current)
    assert max(abs(a - b) for a, b in zip(truth, guess)) < 2e-4
    assert max(abs(a - b) for a, b in zip(truth, s0)) > 0.05  # and it did move
    assert extrapolate(s0, tau, P, 0.0) == s0
