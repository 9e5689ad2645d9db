"""The PID baseline flown by the daemon in software in the loop (``controller.kind: pid``)."""

import csv
import math

import pytest

from autopilot.sim.harness import run_scenario
from autopilot.sim.sil import run_sil

pytestmark = pytest.mark.slow  # a SIL run: started first (tests/conftest.py)


def test_the_daemon_flies_the_pid_as_the_in_process_loop_does(tmp_path):
    res = run_sil(scenario="line", controller="pid", out=tmp_path, duration=30.0, plot=False)
    assert res.ok and res.summary["controller"] == "pid"
    ref = run_scenario("line", controller="pid", plant="fmu", duration=30.0, actuator_limits=True,
                       record_estimates=False)
    with open(tmp_path / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(ref.states)
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], s[:3]) for r, s in zip(rows, ref.states))
    assert gap < 0.02  # nav position carried at 1 mm, forces at the DBC's resolution
    # the run converges: from 11 m off at the start to the in-process run's error
    assert res.summary["final_position_error_m"] < 0.5 * res.summary["max_position_error_m"]
