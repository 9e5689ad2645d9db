"""Issue 11's figures under ``--nav-noise default`` with the controller the daemon ships and the
navigation's 10 ms latency told to it: position error rms after convergence at most 0.1 m on
``line`` and ``paper``, command rms change at most 3x the noise-free run's (``auv-bench ocean``
has the full-length runs)."""

import math

import pytest

from autopilot.core.controller import ControllerGains
from autopilot.sim.harness import position_errors, run_scenario
from autopilot.sim.navigation_errors import from_choice

DAEMON_WITH_LATENCY = ControllerGains(nav_filter_bw=4.0, current_gain_filtered=0.0, nav_latency_s=0.01)
#: (scenario, duration [s], start of the window after convergence [s])
CASES = (("paper", 130.0, 80.0), ("line", 100.0, 60.0))


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def runs(request):
    sc, duration, start = request.param

    def fly(noise, gains):
        return run_scenario(sc, duration=duration, actuator_limits=True, current_compensation=True,
                            record_estimates=False, nav_errors=from_choice(noise, 1), gains=gains)
    return start, fly("default", DAEMON_WITH_LATENCY), fly("off", ControllerGains(nav_filter_bw=4.0)), \
        fly("default", ControllerGains(nav_filter_bw=4.0))


def rms_after(res, start):
    err = [e for t, e in zip(res.t, position_errors(res)) if t >= start]
    return math.sqrt(sum(e * e for e in err) / len(err))


def test_position_error_after_convergence_within_10cm(runs):
    start, noisy, _, unlagged = runs
    assert rms_after(noisy, start) <= 0.1
    assert rms_after(noisy, start) < rms_after(unlagged, start)  # the latency compensation is what helps


def test_command_change_under_noise_within_3x_the_noise_free(runs):
    _, noisy, clean, _ = runs
    for axis, v in noisy.summary["command_rms_change"].items():
        assert v <= 3.0 * clean.summary["command_rms_change"][axis], axis
