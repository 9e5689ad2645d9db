"""SIL (the real daemon over CAN, the plant FMU, lock step): a mission with a 20 s hold at a waypoint,
a loiter of 2 turns and a 10 s hold with a 0.5 m acceptance radius (as missions planned for other
vehicles carry), uploaded and started with ``auv-mission`` as a user would; asserted from
timeseries.csv (the plant's own state), the ground station's MISSION_ITEM_REACHED and STATUSTEXT."""

import csv
import math

import pytest

from autopilot.sim.sil import run_sil

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

HOLD_POINT, HOLD_ACCEPTANCE_M, HOLD_S = (60.0, 60.0), 8.0, 20.0
LOITER_CENTRE, LOITER_RADIUS_M, TURNS = (0.0, 60.0), 20.0, 2
TIGHT_POINT, TIGHT_ACCEPTANCE_M, TIGHT_HOLD_S = (0.0, 0.0), 0.5, 10.0

MISSION = f"""
format: auv-mission/1
items:
  - speed: 1.5
  - waypoint: {{north: 60, east: 0, depth: 5, radius: 4}}
  - waypoint: {{north: {HOLD_POINT[0]}, east: {HOLD_POINT[1]}, depth: 5, radius: {HOLD_ACCEPTANCE_M}, hold: {HOLD_S}}}
  - loiter: {{north: {LOITER_CENTRE[0]}, east: {LOITER_CENTRE[1]}, depth: 5, radius: {LOITER_RADIUS_M}, turns: {TURNS}}}
  - waypoint: {{north: {TIGHT_POINT[0]}, east: {TIGHT_POINT[1]}, depth: 5, radius: {TIGHT_ACCEPTANCE_M}, hold: {TIGHT_HOLD_S}}}
"""


def statustexts(tlog) -> list[str]:
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    log, out = mavutil.mavlink_connection(str(tlog)), []
    while (m := log.recv_match(type="STATUSTEXT")) is not None:
        out.append(m.text)
    return out


def _track(path):
    with open(path, encoding="utf-8") as fh:
        return [(float(r["t"]), float(r["x"]), float(r["y"])) for r in csv.DictReader(fh)]


def longest_stay_s(track, centre, radius_m):
    best, since = 0.0, None
    for t, n, e in track:
        if math.hypot(n - centre[0], e - centre[1]) <= radius_m:
            since = t if since is None else since
            best = max(best, t - since)
        else:
            since = None
    return best


def turns_on_circle(track, centre, radius_m):
    """Turns swept about ``centre`` (clockwise positive) while within 20 % of the circle."""
    swept, last = 0.0, None
    for _, n, e in track:
        on = abs(math.hypot(n - centre[0], e - centre[1]) - radius_m) <= 0.2 * radius_m
        b = math.atan2(e - centre[1], n - centre[0])
        if on and last is not None:
            swept += (b - last + math.pi) % (2 * math.pi) - math.pi
        last = b if on else None
    return swept / (2 * math.pi)


@pytest.mark.timeout(1500)
def test_hold_and_loiter_turns_flown_in_sil(tmp_path):
    mission = tmp_path / "hold_loiter.yaml"
    mission.write_text(MISSION)
    res = run_sil(mission=mission, out=tmp_path / "run", plot=False)  # limited by the planned time
    s = res.summary
    assert s["mission_complete"] and s["stopped_by"] == "mission_complete", s
    assert s["mission_reached_seqs"] == [1, 2, 3, 4]
    track = _track(tmp_path / "run" / "timeseries.csv")
    stay = longest_stay_s(track, HOLD_POINT, HOLD_ACCEPTANCE_M)
    assert stay >= HOLD_S, stay  # the whole hold inside the acceptance radius
    assert stay <= HOLD_S + 60.0, stay  # and then it went on (the clock starts once on the circle)
    turns = turns_on_circle(track, LOITER_CENTRE, LOITER_RADIUS_M)
    assert TURNS <= turns <= TURNS + 0.5, turns
    # the 0.5 m hold (refused whole before): flown on the vehicle's tightest circle, and said so
    from autopilot.core.loiter import min_loiter_radius_m
    from autopilot.sim.scenarios import SCENARIOS
    from mission.model import HOLD_MARGIN

    smallest = min_loiter_radius_m(SCENARIOS["box_mission"].nominal, 0.3, 0.12)
    tight = longest_stay_s(track, TIGHT_POINT, HOLD_MARGIN * smallest)
    assert tight >= TIGHT_HOLD_S, tight
    texts = statustexts(tmp_path / "run" / "mavlink.tlog")
    assert any(f"hold circle {smallest:.1f} m > radius {TIGHT_ACCEPTANCE_M:g} m" in t for t in texts), texts
    print(f"hold: {stay:.1f} s inside {HOLD_ACCEPTANCE_M} m; tight hold {tight:.1f} s inside "
          f"{HOLD_MARGIN * smallest:.1f} m; loiter: {turns:.2f} turns; "
          f"wall {s['wall_time_s']:.0f} s")
