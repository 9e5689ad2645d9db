"""``run_scenario`` flies a covered run with the compiled loop (``simulator="auto"``, the default):
the same time series and summary as the Python loop (``simulator="scalar"``), bit for bit, and the
same error where the controller raises."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from autopilot.core.controller import ControllerInputError
from autopilot.core.params import ConfigError
from autopilot.sim import batch
from autopilot.sim.harness import run_scenario
from autopilot.sim.navigation_errors import NavErrorModel, NavigationErrors, SignalErrors, from_choice
from autopilot.sim.ocean import Current, CurrentVariation
from autopilot.sim.scenarios import get_scenario

SERIES = ("t", "states", "refs", "taus", "ratios", "navs", "applied", "saturated_steps", "current_estimates",
          "waypoint_events")
TIMING = ("wall_time_s", "realtime_factor", "steps_in_python")  # and which loop flew the steps


def nav_noise(seed: int) -> NavigationErrors:
    """White noise, Gauss-Markov errors, latencies of 0 to 4 ticks and a quantum on some signals."""
    sig = tuple(SignalErrors(noise=0.01 * (i + 1), bias=0.001 * i, markov_std=0.02, markov_time_s=30.0,
                             delay_s=0.01 * (i % 5), quantum=0.002 if i % 3 == 0 else 0.0)
                for i in range(10))
    return NavigationErrors(NavErrorModel(sig, "test"), seed)


CASES = {
    "paper": lambda: dict(scenario="paper", duration=20.0),
    "limits, current, nav noise": lambda: dict(scenario="paper", duration=12.0, actuator_limits=True,
                                               actuator_aware=False, estimate_factor=2.0,
                                               current=Current(0.2, 45.0), nav_errors=nav_noise(7)),
    "helix, no estimates recorded": lambda: dict(scenario="helix", duration=10.0, record_estimates=False),
    "the default navigation errors: latency, quantum": lambda: dict(scenario="paper", duration=10.0,
                                                                    nav_errors=from_choice("default", 3)),
    "a varying current": lambda: dict(scenario="line", duration=10.0,
                                      current=Current(0.2, 30.0, CurrentVariation(4.0, 0.1, 25.0))),
    "auv-sim run's defaults: limits, aware": lambda: dict(scenario="paper", duration=12.0, actuator_limits=True,
                                                          actuator_aware=True, estimate_factor=1.8),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_run_has_the_time_series_and_summary_of_the_python_loop(case):
    assert isinstance(batch.prepare(**CASES[case]()), batch.RunSetup)  # covered: "auto" is the compiled loop
    fast = run_scenario(**CASES[case](), simulator="auto")
    slow = run_scenario(**CASES[case](), simulator="scalar")
    for name in SERIES:
        assert getattr(fast, name) == getattr(slow, name), name
    assert {k: v for k, v in fast.summary.items() if k not in TIMING} == \
        {k: v for k, v in slow.summary.items() if k not in TIMING}


def test_a_failing_run_raises_the_error_of_the_python_loop():
    sc = replace(get_scenario("paper"), vehicle_initial_state=(30.0, 90.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0))
    errors = []
    for simulator in ("auto", "scalar"):
        with pytest.raises(ControllerInputError) as info:
            run_scenario(sc, duration=1.0, simulator=simulator)
        errors.append(str(info.value))
    assert errors[0] == errors[1] and "state.v" in errors[0]


def test_an_unknown_simulator_is_refused():
    with pytest.raises(ConfigError, match="simulator"):
        run_scenario("paper", duration=1.0, simulator="gpu")


def test_progress_is_reported_at_the_steps_the_python_loop_reports_it():
    calls = {"auto": [], "scalar": []}
    for simulator, seen in calls.items():
        run_scenario("paper", duration=5.55, simulator=simulator, progress=lambda k, n, seen=seen: seen.append((k, n)))
    assert calls["auto"] == calls["scalar"] and calls["auto"][-1] == (500, 555)
