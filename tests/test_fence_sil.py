"""SIL: the unmodified daemon against the plant FMU. A mission the fence allows (uploaded from a .plan
with its geoFence by ``auv-mission upload``, as a user would) and a current across it that pushes the
vehicle out: the fence failsafe within two control periods of the breach (from the bridge's rows and
the daemon's flight log). In still water the same plan flies without a failsafe."""

from __future__ import annotations

import csv

from autopilot.sim.ocean import Current
from autopilot.sim.sil import run_sil
from mission import fence as geofence
from mission import model as mm
from mission import plan_fence

HALF_WIDTH_M = 4.0  # the corridor's half width: a 0.6 m/s cross current sets the vehicle ~5 m off its line


def corridor_plan(path):
    mission = mm.Mission((mm.waypoint(30, 0, 5), mm.waypoint(150, 0, 5)))
    corners = [(-30, -HALF_WIDTH_M), (200, -HALF_WIDTH_M), (200, HALF_WIDTH_M), (-30, HALF_WIDTH_M)]
    fence = mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.MAV_FRAME_LOCAL_NED, 4,
                                          0, 0, 0, n, e, 0) for n, e in corners], mm.MISSION_TYPE_FENCE)
    path.write_text(plan_fence.format_plan(mission, fence, mm.Mission((), mm.MISSION_TYPE_RALLY), mm.Origin()))
    # what the vehicle stores: lat/lon as MISSION_ITEM_INT carries them
    return geofence.from_mission(plan_fence.parse_sections(path.read_text())[0].normalized(), mm.Origin())


def flight_log(path):
    with open(path, encoding="utf-8") as fh:
        return {int(r["tick"]): r for r in csv.DictReader(fh)}


def test_a_cross_current_pushes_the_vehicle_out_and_the_fence_failsafe_follows(tmp_path):
    plan = tmp_path / "corridor.plan"
    fence = corridor_plan(plan)
    res = run_sil(mission=plan, out=tmp_path / "run", duration=45.0, plot=True, current=Current.parse("0.6@90"))
    rows = res.rows
    k_out = next(k for k, r in enumerate(rows) if fence.breach(r[2][0], r[2][1], r[2][2]) is not None)
    k_fs = next(k for k, r in enumerate(rows) if r[5])
    assert rows[k_out][1] > 5.0, "the breach came from the drift along the leg, not from the start"
    assert 0 <= k_fs - k_out <= 2, (rows[k_out][1], rows[k_fs][1])
    log = flight_log(tmp_path / "run" / "flight_log.csv")
    entry = log[rows[k_fs][0]]
    assert entry["failsafe"] == "fence" and entry["mode"] == "RETURN", entry
    assert all(log[r[0]]["mode"] == "MISSION" for r in rows[k_out - 200:k_out] if r[0] in log)
    assert "fence breach: outside the inclusion polygon" in (tmp_path / "run" / "daemon.log").read_text()
    assert (tmp_path / "run" / "trajectory_plan.png").stat().st_size > 0  # the plan, the track and the fence


def test_in_still_water_the_same_plan_flies_without_a_failsafe(tmp_path):
    plan = tmp_path / "corridor.plan"
    fence = corridor_plan(plan)
    res = run_sil(mission=plan, out=tmp_path / "run", duration=45.0, plot=False)
    assert all(fence.breach(r[2][0], r[2][1], r[2][2]) is None for r in res.rows)
    assert not any(r[5] for r in res.rows)
    assert max(r[2][0] for r in res.rows) > 50.0
