"""Software in the loop over DroneCAN: the daemon drives the bridge's ``dronecan`` ESC node.

One short flight (the paper's reference, 15 s): the trajectory stays within the wire's quantisation
of the in-process run with the same plant, as the DBC run does (tests/test_sil.py; the box mission
over both protocols is compared in docs/guides/dronecan.md).
"""

import csv
import math

import pytest

from autopilot.sim.harness import run_scenario
from autopilot.sim.sil import run_sil

pytestmark = pytest.mark.slow

DURATION_S = 15.0


def test_paper_run_over_dronecan_matches_in_process(tmp_path):
    res = run_sil(scenario="paper", out=tmp_path, duration=DURATION_S, plot=False, can_protocol="dronecan")
    s = res.summary
    assert s["can_protocol"] == "dronecan" and s["daemon_exit_code"] == 0
    assert s["dronecan_peer_transfer_errors"] == 0
    assert s["failsafe_first_t_s"] is None  # the simulated ESCs answer: no actuator fault
    ref = run_scenario("paper", plant="fmu", duration=DURATION_S, record_estimates=False)
    with open(tmp_path / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(ref.states)
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], st[:3]) for r, st in zip(rows, ref.states))
    assert gap < 0.01, gap  # int14 commands: 1.5 N steps on the main thruster, 0.24 N on the vertical ones
    assert math.dist([float(rows[-1][k]) for k in "xyz"], [0.0, 0.0, 0.0]) > 1.0  # it flew on DroneCAN thrust
    # the bridge's simulated ESCs answered: their feedback is in the daemon's flight log
    with open(tmp_path / "flight_log.csv") as fh:
        log = [r for r in csv.DictReader(fh) if r["voltage_0"]]
    assert log and all(r["online_4"] == "1" for r in log[-10:]) and float(log[-1]["voltage_0"]) == 48.0
    assert any(int(r["rpm_0"]) != 0 for r in log)
    # the bus log has the DroneCAN side, and auv-log's export decodes it
    from autopilot.logs.export import RunClock, can_source

    _, recs = can_source(tmp_path / "can.log", RunClock([0.0, 1.0], [0.0, 1.0]))
    raw = [r.data for r in recs if r.topic == "/can/dronecan/esc.RawCommand"]
    assert len(raw) >= len(rows) and all(r["source"] == 10 and len(r["cmd"]) == 5 for r in raw)
    assert any(r.topic == "/can/dronecan/esc.Status" and r.data["voltage_v"] == 48.0 for r in recs)
    assert not [r for r in recs if r.topic == "/can/undecodable"]
