"""Who may command the vehicle (issue 20, defect 3): without signing, a peer that never sent a GCS
heartbeat could arm, set a parameter, clear the mission and stream a setpoint. Now only ground
stations change the state (autopilot/links/mavlink/access.py); stream-rate requests change only the
requester's own streams. A real server process (the standalone vehicle) and real pymavlink peers
over UDP loopback; one in-process server for ``mavlink.gcs_sysids``."""

from __future__ import annotations

import threading
import time

import pytest

from autopilot.links.mavlink.access import SIGNING_OFF_WARNING
from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
from autopilot.links.mavlink.vehicle import StandaloneVehicle
from mission import model as mm
from mission.client import MissionClient
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission

M = mavlink
POSE = (3.0, -4.0, 12.5, 0.1, 1.0, 1.2, 0.0, 0.0, 0.01, 0.02)
BOX = mm.Mission((mm.waypoint(1, 1, 1), mm.waypoint(2, 2, 2)))


@pytest.fixture
def server(tmp_path):
    with ServerProcess(tmp_path, extra=["--pose", ",".join(map(str, POSE))]) as s:
        with MissionClient(s.url, timeout_s=0.5) as c:
            c.upload(BOX)
        yield s


def armed(gcs) -> bool:
    hb = gcs.recv("HEARTBEAT", 3)
    return bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def test_a_peer_without_a_gcs_heartbeat_changes_nothing_and_is_told_once(server):
    gcs = Gcs(server.url, sysid=210)
    gcs.connect()
    stranger = Gcs(server.url, sysid=77)  # never sends a heartbeat
    stranger.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    stranger.mav.param_set_send(1, 1, b"GUI_LOOKAHEAD", 11.0, M.MAV_PARAM_TYPE_REAL32)
    stranger.mav.mission_clear_all_send(1, 1, 0)
    stranger.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, 5, 6, 7,
                                                    0, 0, 0, 0, 0, 0, 0, 0)
    stranger.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    got = stranger.collect(["STATUSTEXT", "COMMAND_ACK", "MISSION_ACK", "PARAM_VALUE"], 2.5)  # the last: 1.5 s
    by = {t: [m for m in got if m.get_type() == t] for t in ("STATUSTEXT", "COMMAND_ACK", "MISSION_ACK", "PARAM_VALUE")}
    assert [m.result for m in by["COMMAND_ACK"]] == [M.MAV_RESULT_DENIED] * 2
    assert [m.type for m in by["MISSION_ACK"]] == [M.MAV_MISSION_DENIED]
    kept = by["PARAM_VALUE"][0]
    assert kept.param_id == "GUI_LOOKAHEAD" and kept.param_value != 11.0  # the value in force
    assert [t.text for t in by["STATUSTEXT"]] == ["denied arming: 77/190 sent no GCS heartbeat"]  # one
    assert not armed(gcs)
    assert gcs.collect(["POSITION_TARGET_LOCAL_NED"], 0.5) == []  # the setpoint was not taken
    assert read_state_mission(server.state_dir).same(BOX.normalized())
    with MissionClient(server.url, timeout_s=0.5) as c:  # a ground station: all of it works
        assert c.get_param("GUI_LOOKAHEAD") == kept.param_value
        c.set_param("GUI_LOOKAHEAD", 11.0)
        c.arm(True)
        c.arm(False)
        c.clear()


def test_a_heartbeat_older_than_fs_gcs_tmo_no_longer_commands(server):
    gcs = Gcs(server.url, sysid=211)
    first = [gcs.connect()] + gcs.collect(["STATUSTEXT"], 0.5)
    assert any(getattr(m, "text", "") == SIGNING_OFF_WARNING for m in first)  # signing off: it says so
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_ACCEPTED
    with MissionClient(server.url, timeout_s=0.5) as c:
        c.set_param("FS_GCS_TMO", 1.0)
    time.sleep(1.3)
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)  # no heartbeat
    assert gcs.recv("COMMAND_ACK", 2).result == M.MAV_RESULT_DENIED
    gcs.heartbeat()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_ACCEPTED


def test_a_stream_rate_request_changes_only_the_requesters_streams(server):
    a, b = Gcs(server.url, sysid=212), Gcs(server.url, sysid=213)
    a.connect()
    b.connect()
    att = M.MAVLINK_MSG_ID_ATTITUDE
    assert a.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 1).result == M.MAV_RESULT_ACCEPTED  # 1 us: floored
    a.collect(["ATTITUDE"], 0.3)
    b.collect(["ATTITUDE"], 0.3)
    counts = {}
    threads = [threading.Thread(target=lambda g=g: counts.__setitem__(g, len(g.collect(["ATTITUDE"], 2.0))))
               for g in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert counts[a] >= 80, counts  # the requester: its own 100 Hz (MIN_INTERVAL_S), at least 40/s loaded
    assert 10 <= counts[b] <= 30, counts  # the other: the link's 10 Hz, as before
    a.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert a.recv("MESSAGE_INTERVAL", 2).interval_us == 10_000
    b.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert b.recv("MESSAGE_INTERVAL", 2).interval_us == 100_000


def test_gcs_sysids_limits_the_ground_stations(tmp_path):
    srv = MavlinkServer(StandaloneVehicle(POSE), ServerConfig(connect="udpin:127.0.0.1:0", state_dir=tmp_path,
                                                              gcs_sysids=(200,))).start()
    url = f"udpout:127.0.0.1:{srv.local_port}"
    try:
        other = Gcs(url, sysid=201)
        other.heartbeat()  # a GCS heartbeat, but not from a listed system: neither telemetry nor commands
        assert other.recv("HEARTBEAT", 1.5) is None
        other.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        got = other.collect(["STATUSTEXT", "COMMAND_ACK"], 1.0)
        assert [getattr(m, "text", m.get_type()) for m in got] == ["denied arming: sysid 201 not in gcs_sysids",
                                                                   "COMMAND_ACK"]
        assert got[1].result == M.MAV_RESULT_DENIED
        listed = Gcs(url, sysid=200)
        listed.connect()
        assert listed.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    finally:
        srv.stop()


def test_a_state_change_just_before_the_first_heartbeat_waits_for_it(server):
    """MAVProxy's ``--cmd`` runs as soon as it hears the vehicle, about a second before its own first
    heartbeat: the request waits for that heartbeat (HEARTBEAT_GRACE_S) instead of being denied."""
    g = Gcs(server.url, sysid=214)
    g.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    assert g.recv("COMMAND_ACK", 0.5) is None  # held
    g.heartbeat()
    assert g.recv("COMMAND_ACK", 2).result == M.MAV_RESULT_ACCEPTED
