"""Third-party ground stations with the flown items (holds, loiters, delay, jump; issue 12 part 1):
MAVProxy and MAVSDK upload, download and start such a mission against the vehicle server; each
refused item is answered with its MAV_MISSION_RESULT and a STATUSTEXT naming the item, the field and
the reason, and the previous mission stays (real pymavlink over loopback)."""

from __future__ import annotations

import math

import pytest

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
from autopilot.links.mavlink.vehicle import StandaloneVehicle, VehicleMode
from mission import formats
from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission
from tests.ci_required import needs_mavproxy
from tests.test_mavlink_mavproxy import MavProxy, near

ORIGIN = mm.Origin(43.0, 5.0, 0.0)


def g(north: float, east: float) -> tuple[float, float]:
    lat, lon = ORIGIN.to_latlon(north, east)
    return round(lat, 6), round(lon, 6)  # MAVProxy saves lat/lon with %f


def items_mission() -> mm.Mission:
    """Hold, loiter turns and time, delay, a jump, RTL: global frame (MAVProxy scales x/y as lat/lon)."""
    rel = mm.MAV_FRAME_GLOBAL_RELATIVE_ALT
    return mm.Mission((
        mm.change_speed(1.25),  # exact in float32: MAVProxy saves %f
        mm.MissionItem(mm.CMD_NAV_WAYPOINT, rel, 20.0, 8.0, 0, 0, *g(40, 0), -5.0),
        mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, rel, 2.0, 0, 20.0, 0, *g(0, 80), -5.0),
        mm.MissionItem(mm.CMD_NAV_LOITER_TIME, rel, 30.0, 0, -20.0, 0, *g(0, 80), -5.0),
        mm.MissionItem(mm.CMD_NAV_DELAY, mm.MAV_FRAME_MISSION, 5.0),
        mm.MissionItem(mm.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, 1.0, 1.0),
        mm.return_to_launch(),
    ))


@needs_mavproxy
def test_mavproxy_uploads_downloads_and_starts_holds_loiters_and_a_jump(tmp_path):
    mission = items_mission()
    mm.validate_mission(mission, mm.MissionLimits(origin=ORIGIN))
    formats.save(mission, tmp_path / "items.txt")
    # a 10 s hold inside 0.5 m, as missions planned for other vehicles carry: refused whole before
    tight = mm.Mission(mission.items[:1] + (mm.MissionItem(16, 3, 10.0, 0.5, 0, 0, *g(40, 0), -5.0),))
    formats.save(tight, tmp_path / "tight.txt")
    with ServerProcess(tmp_path / "state", extra=["--origin", "43,5,0"]) as srv:
        mp = MavProxy(srv.url, tmp_path)
        try:
            mp.expect("Detected vehicle 1:1", 15)
            mp.send("wp load items.txt")
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            assert near(read_state_mission(srv.state_dir), mission.normalized())
            mp.send("wp load tight.txt")  # tighter than the vehicle circles: held on its own circle
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            assert near(read_state_mission(srv.state_dir), tight.normalized())
            mp.send("wp load items.txt")
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            assert near(read_state_mission(srv.state_dir), mission.normalized())
            mp.send("wp save back.txt")
            mp.expect(f"Saved {len(mission)} waypoints to back.txt")
            assert near(formats.load(tmp_path / "back.txt"), mission.normalized())
            mp.send("arm throttle")
            mp.expect("COMPONENT_ARM_DISARM: ACCEPTED")
            mp.send("long MISSION_START 0 0")
            mp.expect("MISSION_START: ACCEPTED")
        finally:
            mp.close()
        assert srv.alive()


def test_mavsdk_uploads_downloads_and_starts_holds_loiters_and_a_jump(tmp_path):
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.mission_raw.mission_raw import MissionRawError
    from tests.test_mavlink_mavsdk import Sdk, from_raw, to_raw

    mission = items_mission()
    with ServerProcess(tmp_path / "state", extra=["--origin", "43,5,0"]) as srv:
        sdk = Sdk(f"udpout://127.0.0.1:{srv.port}")
        gcs = Gcs(srv.url, sysid=77)
        gcs.connect()
        try:
            mr = MissionRaw(sdk.system)
            mr.upload_mission(to_raw(mission))
            assert read_state_mission(srv.state_dir).same(mission.normalized())
            assert from_raw(mr.download_mission()).same(mission.normalized())
            bad_jump = mm.Mission(mission.items[:5] + (mm.MissionItem(mm.CMD_DO_JUMP, 2, 40.0, 1.0),))
            with pytest.raises(MissionRawError):
                mr.upload_mission(to_raw(bad_jump))
            assert from_raw(mr.download_mission()).same(mission.normalized())
            Action(sdk.system).arm()
            mr.start_mission()
            hb = gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == VehicleMode.MISSION.custom_mode)
            assert hb is not None
            mc = gcs.recv("MISSION_CURRENT", 3, lambda m: m.mission_state == mavlink.MISSION_STATE_ACTIVE)
            assert mc is not None and mc.total == len(mission) and mc.mission_mode == 1
            Action(sdk.system).disarm()
        finally:
            gcs.close()
            sdk.close()


# (item, MAV_MISSION_RESULT, what the STATUSTEXT must say) -- item 1 of [waypoint, item, waypoint]
REFUSED = [
    (mm.MissionItem(16, 1, -2.0, 6.0, 0, 0, 40, 0, 5), mavlink.MAV_MISSION_INVALID_PARAM1, "param1 hold time"),
    (mm.MissionItem(16, 1, 0, 4.0, math.inf, 0, 40, 0, 5), mavlink.MAV_MISSION_INVALID_PARAM3, "param3 pass radius"),
    (mm.MissionItem(18, 1, 0.0, 0, 20.0, 0, 0, 60, 5), mavlink.MAV_MISSION_INVALID_PARAM1, "param1 turns"),
    (mm.MissionItem(18, 1, 2.0, 0, 1.5, 0, 0, 60, 5), mavlink.MAV_MISSION_INVALID_PARAM3, "param3 radius 1.5"),
    (mm.MissionItem(19, 1, -1.0, 0, 20.0, 0, 0, 60, 5), mavlink.MAV_MISSION_INVALID_PARAM1, "param1 loiter time"),
    (mm.MissionItem(17, 1, 0, 0, 20.0, 0, 0, 60, 500), mavlink.MAV_MISSION_INVALID_PARAM7, "depth 500"),
    (mm.MissionItem(93, 2, -1.0, 12, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM1, "time-of-day"),
    (mm.MissionItem(177, 2, 0.5, 1.0), mavlink.MAV_MISSION_INVALID_PARAM1, "param1 jump target"),
    (mm.MissionItem(177, 2, 0.0, -5.0), mavlink.MAV_MISSION_INVALID_PARAM2, "param2 repeat count"),
    (mm.MissionItem(177, 2, 9.0, 1.0), mavlink.MAV_MISSION_INVALID_PARAM1, "no such other item"),  # whole list
    (mm.MissionItem(22, 2, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED, "command 22 not supported"),
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = MavlinkServer(StandaloneVehicle(), ServerConfig(connect="udpin:127.0.0.1:0",
                                                          state_dir=tmp_path_factory.mktemp("state"))).start()
    yield srv
    srv.stop()


@pytest.mark.parametrize("item, result, says", REFUSED, ids=[r[2] for r in REFUSED])
def test_each_refused_item_names_field_and_reason_and_the_previous_mission_stays(server, item, result, says):
    before = mm.Mission((mm.waypoint(10, 0, 5), mm.waypoint(10, 10, 5)))
    with MissionClient(f"udpout:127.0.0.1:{server.local_port}") as c:
        c.upload(before)
        with pytest.raises(MissionError) as ei:
            c.upload(mm.Mission((mm.waypoint(0, 0, 5), item, mm.waypoint(20, 0, 5))))
        assert ei.value.result == result
        text = str(ei.value)
        assert "item 1: " in text and says in text, text
        assert c.download().same(before.normalized())


def test_set_current_while_running_flies_on_from_it_keeping_or_resetting_the_jump_counters(server):
    v = server.vehicle
    m = mm.Mission((mm.waypoint(10, 0, 5), mm.waypoint(10, 10, 5), mm.MissionItem(177, 2, 0, 3),
                    mm.waypoint(0, 10, 5)))
    with MissionClient(f"udpout:127.0.0.1:{server.local_port}") as c:
        c.upload(m)
        c.arm(True)
        c.start(0)
        fp = server.active_mission().plan.fingerprint
        from mission.executor import Progress

        server.set_progress(Progress(fp, 1, ((2, 2),)))  # as the daemon reports: second loop done
        c.set_current(3)  # DO_SET_MISSION_CURRENT while running: the vehicle is restarted there
        assert v.mission_first_seq == 3 and v.mission_running()
        plan = server.mission_plan()
        assert (plan.start_seq, plan.start_jumps) == (3, ((2, 2),))  # counters kept
        c.set_current(0, reset=True)
        plan = server.mission_plan()
        assert v.mission_first_seq == 0 and (plan.start_seq, plan.start_jumps) == (0, ())
        c.start(-1)  # a resume after that: from the item set, the counters as they are now
        assert server.mission_plan().start_seq == 0
        c.arm(False)


def test_partial_list_update_refused_with_the_reason(server):
    g_ = Gcs(f"udpout:127.0.0.1:{server.local_port}", sysid=78)
    try:
        g_.connect()
        g_.mav.mission_write_partial_list_send(1, 1, 0, 1, 0)
        got = g_.collect(["MISSION_ACK", "STATUSTEXT"], 1.5)  # the reason comes just before the ACK
        assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [mavlink.MAV_MISSION_UNSUPPORTED]
        assert any("partial" in m.text and "send all" in m.text for m in got if m.get_type() == "STATUSTEXT")
    finally:
        g_.close()


def test_rally_points_reach_the_plan_the_vehicle_flies(server):
    rally = mm.Mission((mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0, 80, 0, 3),
                        mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0, 0, 90, 0)), mm.MISSION_TYPE_RALLY)
    m = mm.Mission((mm.waypoint(10, 0, 5), mm.return_to_launch()))
    with MissionClient(f"udpout:127.0.0.1:{server.local_port}") as c:
        c.upload(m)
        c.upload(rally)  # after the mission: the plan is rebuilt with them (RTL: the nearest one)
        assert server.mission_plan().rally == ((80.0, 0.0, 0.0), (0.0, 90.0, 0.0))  # at the surface
        c.clear(mm.MISSION_TYPE_RALLY)
        assert server.mission_plan().rally == ()
