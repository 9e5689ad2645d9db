"""What a stranger on the link can no longer do (issue 14, defects 2, 5 and 6).

Each test runs a real vehicle server process on UDP loopback; ground stations are raw pymavlink
connections (one per source port), a stranger is one that never says it is a ground station.
"""

from __future__ import annotations

import statistics
import time

import pytest

from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission

HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT


@pytest.fixture
def server(tmp_path):
    with ServerProcess(tmp_path / "state", extra=["--mission-timeout", "0.3", "--mission-retries", "2"]) as s:
        yield s


def _heartbeat_gaps(g: Gcs, seconds: float) -> list[float]:
    """Arrival times of the vehicle's heartbeats over ``seconds`` -> the gaps between them [s]."""
    times, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        g.heartbeat()
        for _ in g.collect(["HEARTBEAT"], min(0.5, max(0.01, end - time.monotonic()))):
            times.append(time.monotonic())
    return [b - a for a, b in zip(times, times[1:])]


# -- defect 2: the heartbeat cannot be switched off -----------------------------------------------------
def test_heartbeat_interval_cannot_be_stretched_and_streams_are_clamped(server):
    g = Gcs(server.url, sysid=201)
    g.connect()
    for interval_us in (1e12, 5e6, -1.0, 1.0):  # 11.6 days, 5 s, "off", 1 us (a flood)
        ack = g.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, HEARTBEAT, interval_us)
        assert ack.result == mavlink.MAV_RESULT_DENIED, interval_us
    gaps = _heartbeat_gaps(g, 3.0)
    assert len(gaps) >= 2 and max(gaps) <= 1.5, gaps
    # within the bounds it may be changed: 2 Hz
    ack = g.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, HEARTBEAT, 5e5)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gaps = _heartbeat_gaps(g, 2.0)
    # the median, not the largest gap: on a loaded machine one heartbeat can leave late and the next
    # on time (gaps 1.0 s and 2 us, seen in CI with the suite on two workers); 1 Hz would give 1.0 s
    assert 3 <= len(gaps) <= 8 and statistics.median(gaps) <= 0.8, gaps
    # any other stream: an absurd interval is clamped to at most MAX_INTERVAL_S, not taken as asked
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert g.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 1e12).result == mavlink.MAV_RESULT_ACCEPTED
    g.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert 0 < g.recv("MESSAGE_INTERVAL", 2).interval_us <= 10_000_000
    g.close()


# -- defect 5: the upload slot belongs to one partner ---------------------------------------------------
def test_a_stranger_cannot_hold_the_upload_slot_against_a_ground_station(server):
    stranger = Gcs(server.url, sysid=77)  # never sends a GCS heartbeat
    stranger.mav.mission_count_send(1, 1, 5, 0)
    ack = stranger.recv("MISSION_ACK", 2)  # not even the slot (issue 20: only ground stations write)
    assert ack is not None and ack.type == mavlink.MAV_MISSION_DENIED
    box = mm.Mission((mm.waypoint(1, 1, 1), mm.waypoint(2, 2, 2), mm.waypoint(3, 3, 3)))
    with MissionClient(server.url, timeout_s=0.5, retries=1) as c:  # a ground station (heartbeat)
        c.upload(box)
    assert read_state_mission(server.state_dir).same(box.normalized())
    stranger.close()


def test_the_slot_owner_finishes_others_are_denied_abandoned_slot_is_freed(server):
    owner, other = Gcs(server.url, sysid=81), Gcs(server.url, sysid=82)
    owner.connect()
    other.connect()
    owner.mav.mission_count_send(1, 1, 2, 0)
    assert owner.recv("MISSION_REQUEST_INT", 2, lambda m: m.target_system == 81).seq == 0
    other.mav.mission_count_send(1, 1, 1, 0)  # a second ground station while the first uploads
    ack = other.recv("MISSION_ACK", 2, lambda m: m.target_system == 82)
    assert ack is not None and ack.type == mavlink.MAV_MISSION_DENIED
    for seq in (0, 1):
        owner.mav.mission_item_int_send(1, 1, seq, mm.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 2, 0, 0, 10 * seq + 1,
                                        5, 3.0, 0)
        if seq == 0:
            assert owner.recv("MISSION_REQUEST_INT", 2, lambda m: m.target_system == 81).seq == 1
    ack = owner.recv("MISSION_ACK", 2, lambda m: m.target_system == 81)
    assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert len(read_state_mission(server.state_dir)) == 2
    # the other one now takes the slot and abandons it; after the timeout the slot is free again
    other.mav.mission_count_send(1, 1, 3, 0)
    assert other.recv("MISSION_REQUEST_INT", 2, lambda m: m.target_system == 82) is not None
    owner.mav.mission_count_send(1, 1, 1, 0)
    assert owner.recv("MISSION_ACK", 2, lambda m: m.target_system == 81).type == mavlink.MAV_MISSION_DENIED
    time.sleep(1.5)  # 0.3 s item timeout x (2 retries + 1)
    owner.mav.mission_count_send(1, 1, 1, 0)
    assert owner.recv("MISSION_REQUEST_INT", 2, lambda m: m.target_system == 81) is not None
    owner.close()
    other.close()


# -- defect 6: no telemetry to strangers, no reply amplification ----------------------------------------
def test_strangers_get_no_telemetry_and_bad_requests_no_flood(server):
    gcs = Gcs(server.url, sysid=210)
    gcs.connect()
    stranger = Gcs(server.url, sysid=66)
    stranger.mav.param_request_read_send(1, 1, b"CTL_D0", -1)  # an answer to its own request: yes
    assert stranger.recv("PARAM_VALUE", 2, lambda m: m.param_id == "CTL_D0") is not None
    assert stranger.collect(["HEARTBEAT", "ATTITUDE", "SYS_STATUS", "MISSION_CURRENT"], 1.5) == []
    # 300 refused PARAM_SETs: the ground station hears nothing of them, the sender a few STATUSTEXTs
    gcs.collect(["STATUSTEXT", "PARAM_VALUE"], 0.2)
    for i in range(300):
        name = b"CTL_D0" if i % 2 else b"NO_SUCH_%d" % i
        stranger.mav.param_set_send(1, 1, name, 1e30, mavlink.MAV_PARAM_TYPE_REAL32)
        if i % 50 == 49:
            time.sleep(0.02)
    to_stranger = stranger.collect(["STATUSTEXT"], 1.0)
    at_gcs = gcs.collect(["STATUSTEXT", "PARAM_VALUE"], 0.5)
    assert at_gcs == [], [m.get_type() for m in at_gcs]
    assert 1 <= len(to_stranger) <= 10, len(to_stranger)
    with MissionClient(server.url, timeout_s=0.5) as c:
        assert c.get_param("CTL_D0") == pytest.approx(2.4)  # unchanged (the default config)
    gcs.close()
    stranger.close()


def test_an_accepted_parameter_change_reaches_every_ground_station(server):
    a, b = Gcs(server.url, sysid=211), Gcs(server.url, sysid=212)
    a.connect()
    b.connect()
    a.mav.param_set_send(1, 1, b"GUI_LOOKAHEAD", 11.0, mavlink.MAV_PARAM_TYPE_REAL32)
    for g in (a, b):  # the parameter protocol: every GCS updates its cache from the broadcast
        m = g.recv("PARAM_VALUE", 2, lambda m: m.param_id == "GUI_LOOKAHEAD")
        assert m is not None and m.param_value == 11.0
    a.close()
    b.close()


def test_mission_client_upload_refused_when_denied(server):
    """A DENIED MISSION_COUNT is an answer: the client reports it at once (not a timeout)."""
    owner = Gcs(server.url, sysid=90)
    owner.connect()
    owner.mav.mission_count_send(1, 1, 4, 0)
    assert owner.recv("MISSION_REQUEST_INT", 2) is not None
    with MissionClient(server.url, timeout_s=0.5, retries=1) as c:
        with pytest.raises(MissionError, match="DENIED"):
            c.upload(mm.Mission((mm.waypoint(1, 1, 1),)))
    owner.close()


# -- a truncated frame in one datagram must not swallow the next datagram ------------------------------
def test_a_truncated_frame_does_not_blind_the_vehicle_to_the_next_datagram(server):
    """A MAVLink 2 header that claims 255 payload bytes and stops: the parser must not take the next
    datagrams (another peer's heartbeat and request) as the rest of it."""
    import socket

    g = Gcs(server.url, sysid=202)
    g.connect()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(b"\xfd\xff\x00\x00\x07\x01\x01", ("127.0.0.1", server.port))   # 7 of 267 bytes
    s.close()
    time.sleep(0.2)   # the server has read the truncated datagram before the request comes
    g.mav.mission_request_list_send(1, 1, 0)   # 14 bytes: on their own far short of what it waits for
    assert g.recv("MISSION_COUNT", 1.0) is not None
