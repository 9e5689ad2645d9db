"""HOLD in software in the loop: the daemon, the CAN bridge and the plant FMU, asserted from timeseries.csv.

The run stops as soon as a mission completes (``run_sil`` ends on "mission complete"), so HOLD is
entered mid-mission, at cruise speed coming out of a 90 degree turn: the ground link is cut and
``failsafe.gcs_lost: hold`` puts the vehicle in HOLD about where its reference was. What follows a
mission is flown as its last item instead: an unlimited loiter at the last waypoint.
"""

import csv
import math

import pytest

from autopilot.sim.sil import Fault, run_sil

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

MISSION = """format: auv-mission/1
items:
  - speed: 1.5
  - waypoint: {north: 40.0, east: 0.0, depth: 5.0, radius: 4.0}
  - waypoint: {north: 40.0, east: 300.0, depth: 5.0, radius: 4.0}
"""
RADIUS_M = 15.0  # the shipped guidance.loiter_radius_m


def _distances(path, centre):
    with open(path, encoding="utf-8") as fh:
        return [(float(r["t"]), math.hypot(float(r["x"]) - centre[0], float(r["y"]) - centre[1]))
                for r in csv.DictReader(fh)]


def _assert_on_the_circle_from(rows, t0):
    assert rows[-1][0] > t0 + 60.0, "the run must go on well after the hold"
    after = [d for t, d in rows if t >= t0 + 20.0]
    assert max(after) <= 1.2 * RADIUS_M, max(after)
    last = [d for t, d in rows if t >= rows[-1][0] - 20.0]
    assert max(abs(d - RADIUS_M) for d in last) < 0.5  # on the circle, not spiralling


def test_hold_in_sil_stays_within_the_loiter_radius_plus_20_percent(tmp_path):
    mission = tmp_path / "short.yaml"
    mission.write_text(MISSION, encoding="utf-8")
    out = tmp_path / "run"
    run_sil(mission=mission, out=out, duration=130.0, plot=False, faults=[Fault.parse("cut_gcs@40:90")],
            overrides={"failsafe.gcs_lost": "hold", "failsafe.gcs_timeout_s": 0.5})
    with open(out / "flight_log.csv", encoding="utf-8") as fh:
        hold = next(r for r in csv.DictReader(fh) if r["mode"] == "HOLD")
    t0, centre = float(hold["t"]), (float(hold["x_d"]), float(hold["y_d"]))
    _assert_on_the_circle_from(_distances(out / "timeseries.csv", centre), t0)
    assert hold["failsafe"] == "gcs_lost"


def test_loiter_after_the_last_waypoint_in_sil_stays_within_the_radius_plus_20_percent(tmp_path):
    mission = tmp_path / "then_loiter.yaml"
    mission.write_text(MISSION.replace("east: 300.0", "east: 50.0")
                       + "  - loiter: {north: 40.0, east: 50.0, depth: 5.0}\n", encoding="utf-8")
    res = run_sil(mission=mission, out=tmp_path / "run", duration=170.0, plot=False)
    assert res.summary["mission_reached_seqs"] == [1, 2]  # both waypoints, then the loiter goes on
    rows = _distances(tmp_path / "run" / "timeseries.csv", (40.0, 50.0))
    t0 = next(t for t, d in rows if d <= 4.0)  # the last waypoint reached: the loiter starts
    _assert_on_the_circle_from(rows, t0)
