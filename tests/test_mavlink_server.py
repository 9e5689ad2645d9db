"""Vehicle side over real UDP loopback: heartbeat, telemetry, commands, parameters, setpoints, FTP.

Most tests talk to a real server process (``python -m autopilot.links.mavlink``); the daemon-facing
API tests run the server in-process (still a real socket and a real pymavlink ground station).
"""

from __future__ import annotations

import math
import struct
import threading
import time

import pytest

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig, decode_mode
from autopilot.links.mavlink.vehicle import StandaloneVehicle, VehicleMode
from autopilot.parameters import PARAMETERS
from mission import model as mm
from mission.client import MissionClient
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink

POSE = (3.0, -4.0, 12.5, 0.1, 1.0, 1.2, 0.0, 0.0, 0.01, 0.02)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("srv_state")
    with ServerProcess(d, extra=["--pose", ",".join(map(str, POSE)), "--origin", "43.0,5.0,0"]) as s:
        yield s


@pytest.fixture
def gcs(server):
    g = Gcs(server.url, sysid=200 + int(time.monotonic() * 1000) % 50)
    g.connect()
    yield g
    # leave the vehicle disarmed for the next test
    g.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    g.close()


def test_heartbeat_and_telemetry(gcs):
    msgs = gcs.collect(["HEARTBEAT", "SYS_STATUS", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                        "MISSION_CURRENT", "EXTENDED_SYS_STATE"], 3.1)
    by = {}
    for m in msgs:
        by.setdefault(m.get_type(), []).append(m)
    hb = by["HEARTBEAT"]
    assert 2 <= len(hb) <= 5  # 1 Hz (plus at most one sent at once to a new GCS)
    h = hb[-1]
    assert h.type == mavlink.MAV_TYPE_SUBMARINE and h.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert h.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert h.system_status == mavlink.MAV_STATE_STANDBY
    assert 20 <= len(by["ATTITUDE"]) <= 40  # 10 Hz
    a = by["ATTITUDE"][-1]
    assert a.pitch == pytest.approx(0.1, abs=1e-6) and a.yaw == pytest.approx(1.0, abs=1e-6)
    lp = by["LOCAL_POSITION_NED"][-1]
    assert (lp.x, lp.y, lp.z) == pytest.approx((3.0, -4.0, 12.5), abs=1e-5)
    assert lp.vx == pytest.approx(1.2 * math.cos(0.1) * math.cos(1.0), abs=1e-4)
    assert lp.vz == pytest.approx(-1.2 * math.sin(0.1), abs=1e-4)
    gp = by["GLOBAL_POSITION_INT"][-1]
    assert gp.relative_alt == -12500 and gp.alt == -12500  # under water: negative altitude
    lat, lon = mm.Origin(43.0, 5.0).to_latlon(3.0, -4.0)
    assert abs(gp.lat - lat * 1e7) <= 1 and abs(gp.lon - lon * 1e7) <= 1
    assert gp.hdg == round(math.degrees(1.0) * 100)
    ss = by["SYS_STATUS"][-1]
    assert ss.voltage_battery == 65535 and ss.battery_remaining == -1  # no battery information
    mc = by["MISSION_CURRENT"][-1]
    assert mc.mission_state in (mavlink.MISSION_STATE_NO_MISSION, mavlink.MISSION_STATE_NOT_STARTED)
    assert by["EXTENDED_SYS_STATE"][-1].landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def _hb(gcs, cond, timeout=2.5):
    """The next heartbeat matching ``cond`` (asked for at once with REQUEST_MESSAGE)."""
    gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
    return gcs.recv("HEARTBEAT", timeout, cond)


def test_arm_disarm_and_modes(gcs, server):
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)  # OFFBOARD while disarmed
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert _hb(gcs, lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    for main, sub, mode in [(6, 0, VehicleMode.OFFBOARD), (4, 3, VehicleMode.HOLD), (4, 5, VehicleMode.RETURN)]:
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, main, sub).result == mavlink.MAV_RESULT_ACCEPTED
        h = _hb(gcs, lambda m: m.custom_mode == mode.custom_mode)
        assert h is not None, mode
        assert h.system_status == mavlink.MAV_STATE_ACTIVE
    # the 32-bit heartbeat encoding in param2 is understood too
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, VehicleMode.OFFBOARD.custom_mode).result == 0
    assert _hb(gcs, lambda m: m.custom_mode == VehicleMode.OFFBOARD.custom_mode) is not None
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 99, 0).result == mavlink.MAV_RESULT_UNSUPPORTED
    # AUTO/MISSION without a mission: DENIED
    with MissionClient(server.url, timeout_s=0.5) as c:
        c.clear()
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == mavlink.MAV_RESULT_DENIED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    h = _hb(gcs, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert h is not None and h.custom_mode == VehicleMode.IDLE.custom_mode
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 7).result == mavlink.MAV_RESULT_DENIED


def test_mission_start_via_px4_mode_and_mission_start(gcs, server):
    url = server.url
    with MissionClient(url, timeout_s=0.5) as c:
        c.upload(mm.Mission((mm.waypoint(1, 1, 1), mm.waypoint(2, 2, 2), mm.waypoint(3, 3, 3))))
    assert gcs.command(mavlink.MAV_CMD_MISSION_START, 0, 2).result == mavlink.MAV_RESULT_DENIED  # disarmed
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(mavlink.MAV_CMD_MISSION_START, 5, 5).result == mavlink.MAV_RESULT_DENIED  # no item 5
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == mavlink.MAV_RESULT_ACCEPTED
    assert _hb(gcs, lambda m: m.custom_mode == VehicleMode.MISSION.custom_mode) is not None
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3)
    assert gcs.command(mavlink.MAV_CMD_MISSION_START, 1, 2).result == mavlink.MAV_RESULT_ACCEPTED
    mc = gcs.recv("MISSION_CURRENT", 2, lambda m: m.seq == 1 and m.mission_state == mavlink.MISSION_STATE_ACTIVE)
    assert mc is not None and mc.total == 3 and mc.mission_mode == 1


@pytest.mark.parametrize("cmd", [mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_NAV_TAKEOFF, 31010,
                                 mavlink.MAV_CMD_PREFLIGHT_CALIBRATION])
def test_unknown_commands_unsupported(gcs, cmd):
    assert gcs.command(cmd, 1, 2, 3).result == mavlink.MAV_RESULT_UNSUPPORTED
    gcs.mav.command_int_send(1, 1, 0, cmd, 0, 0, 1, 2, 3, 4, 0, 0, 0)
    ack = gcs.recv("COMMAND_ACK", 2, lambda m: m.command == cmd and m.target_system == gcs.mav.srcSystem)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_request_message_home_and_version(gcs):
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert ack.target_system == gcs.mav.srcSystem and ack.target_component == gcs.mav.srcComponent
    av = gcs.recv("AUTOPILOT_VERSION", 2)
    caps = av.capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT and caps & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_FTP  # FTP is only NAKed
    assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_TERRAIN
    for cmd, args in [(mavlink.MAV_CMD_GET_HOME_POSITION, ()),
                      (mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,))]:
        assert gcs.command(cmd, *args).result == mavlink.MAV_RESULT_ACCEPTED
        hp = gcs.recv("HOME_POSITION", 2)
        assert (hp.latitude, hp.longitude, hp.altitude) == (430000000, 50000000, 0)
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 9999).result == mavlink.MAV_RESULT_UNSUPPORTED


def test_set_message_interval(gcs):
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 20000).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.collect(["ATTITUDE"], 0.1)
    n50 = len(gcs.collect(["ATTITUDE"], 1.0))
    assert 30 <= n50 <= 60, n50
    gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert gcs.recv("MESSAGE_INTERVAL", 2).interval_us == 20000
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.collect(["ATTITUDE"], 0.1)
    assert len(gcs.collect(["ATTITUDE"], 0.5)) == 0
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.collect(["ATTITUDE"], 0.1)
    assert 6 <= len(gcs.collect(["ATTITUDE"], 1.0)) <= 14  # back to the default 10 Hz
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, -1).result == mavlink.MAV_RESULT_DENIED


def test_ftp_is_nakked(gcs):
    payload = struct.pack("<HBBBBBBI", 7, 0, 4, 0, 0, 0, 0, 0) + b"@PARAM/param.pck"
    gcs.mav.file_transfer_protocol_send(0, 1, 1, list(payload + bytes(251 - len(payload))))
    m = gcs.recv("FILE_TRANSFER_PROTOCOL", 2)
    seq, _session, opcode, size, req = struct.unpack_from("<HBBBB", bytes(m.payload))
    assert (seq, opcode, size, req) == (8, 129, 1, 4)


def _param(gcs, name, timeout=2):
    return gcs.recv("PARAM_VALUE", timeout, lambda m: m.param_id == name)


def test_parameters_list_read_set_and_refusals(gcs):
    gcs.mav.param_request_list_send(1, 1)
    got = {m.param_id: m for m in gcs.collect(["PARAM_VALUE"], 1.0)}
    assert set(got) == {p.name for p in PARAMETERS}
    assert all(m.param_count == len(PARAMETERS) for m in got.values())
    assert got["CTL_D0"].param_value == pytest.approx(2.4) and got["GUI_ACC_RAD"].param_value == 4.0
    assert sorted(m.param_index for m in got.values()) == list(range(len(PARAMETERS)))
    gcs.mav.param_request_read_send(1, 1, b"", got["FS_SP_TMO"].param_index)
    assert _param(gcs, "FS_SP_TMO").param_value == 1.0
    # accepted
    gcs.mav.param_set_send(1, 1, b"GUI_LOOKAHEAD", 12.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert _param(gcs, "GUI_LOOKAHEAD").param_value == 12.0
    # refused: out of range, NaN, inf, non-integer for an integer parameter -> old value stays
    for name, bad in [("GUI_LOOKAHEAD", 1e6), ("GUI_LOOKAHEAD", -1.0), ("GUI_LOOKAHEAD", math.nan),
                      ("GUI_LOOKAHEAD", math.inf), ("FS_SP_ACTION", 1.5)]:
        gcs.mav.param_set_send(1, 1, name.encode(), bad, mavlink.MAV_PARAM_TYPE_REAL32)
        m = _param(gcs, name)
        assert m.param_value == (12.0 if name == "GUI_LOOKAHEAD" else 0.0), (name, bad)
    gcs.mav.param_request_read_send(1, 1, b"GUI_LOOKAHEAD", -1)
    assert _param(gcs, "GUI_LOOKAHEAD").param_value == 12.0
    gcs.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert _param(gcs, "NO_SUCH_PARAM", 0.5) is None


def test_parameters_persist_across_restart(tmp_path):
    with ServerProcess(tmp_path) as s, MissionClient(s.url, timeout_s=0.5) as c:
        assert c.set_param("CTL_C1", 3.5) == 3.5
        assert c.get_param("CTL_C1") == 3.5
    with ServerProcess(tmp_path) as s, MissionClient(s.url, timeout_s=0.5) as c:
        assert c.get_param("CTL_C1") == 3.5
        assert c.get_param("CTL_C2") == 2.0


def test_setpoint_stream_is_echoed(gcs):
    t_end = time.monotonic() + 0.6
    while time.monotonic() < t_end:  # 50 Hz, position + yaw (MAVSDK's mask)
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 2552, 5.0, 6.0, 7.0,
                                                   0, 0, 0, 0, 0, 0, 0.5, 0)
        time.sleep(0.02)
    m = gcs.recv("POSITION_TARGET_LOCAL_NED", 1.0)
    assert m is not None and m.type_mask == 2552
    assert (m.x, m.y, m.z, m.yaw) == pytest.approx((5.0, 6.0, 7.0, 0.5))
    time.sleep(1.3)  # longer than FS_SP_TMO: no more echo
    gcs.collect(["POSITION_TARGET_LOCAL_NED"], 0.1)
    assert gcs.recv("POSITION_TARGET_LOCAL_NED", 0.4) is None


# ------------------------------------------------------------------ in-process: the daemon-facing API
@pytest.fixture
def inproc(tmp_path):
    v = StandaloneVehicle(POSE)
    srv = MavlinkServer(v, ServerConfig(connect="udpin:127.0.0.1:0", state_dir=tmp_path)).start()
    g = Gcs(f"udpout:127.0.0.1:{srv.local_port}", sysid=42)
    g.connect()
    yield srv, v, g
    g.close()
    srv.stop()


def test_setpoint_type_mask_field_by_field(inproc):
    srv, _, g = inproc
    assert srv.latest_setpoint() is None and srv.setpoint_age() is None
    # 2503: velocity + yaw (MAVSDK's offboard velocity mask); position, accel and yaw rate ignored
    g.mav.set_position_target_local_ned_send(123, 1, 1, 1, 2503, 9, 9, 9, 0.5, -0.25, 0.1, 0, 0, 0, 0.75, 0.05)
    time.sleep(0.2)
    sp = srv.latest_setpoint()
    assert sp is not None and sp.type_mask == 2503 and sp.time_boot_ms == 123 and sp.source == (42, 190)
    assert (sp.north_m, sp.east_m, sp.depth_m, sp.yaw_rate_rad_s) == (None, None, None, None)
    assert (sp.vn_mps, sp.ve_mps, sp.vd_mps, sp.yaw_rad) == pytest.approx((0.5, -0.25, 0.1, 0.75))
    age = srv.setpoint_age()
    assert 0.1 < age < 1.0
    # refused: non-finite, deeper than LIM_DEPTH_MAX, too fast, other frame -> the previous one stays
    for args in [(1, 0b110111111000, math.nan, 0, 0), (1, 0b110111111000, 1, 1, 500.0),
                 (1, 0b110111000111, 0, 0, 0, 9.0, 0, 0), (8, 0b110111111000, 1, 1, 1)]:
        frame, mask, *vals = args
        vals += [0.0] * (6 - len(vals))
        g.mav.set_position_target_local_ned_send(5, 1, 1, frame, mask, *vals, 0, 0, 0, 0, 0)
    g.mav.set_position_target_local_ned_send(6, 7, 1, 1, 2552, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0)  # not for us
    time.sleep(0.2)
    assert srv.latest_setpoint() is sp
    assert srv.setpoint_age() > age
    g.mav.set_position_target_local_ned_send(7, 1, 1, 1, 2552, 1.5, 2.5, 3.5, 0, 0, 0, 0, 0, 0, -1.0, 0)
    time.sleep(0.2)
    sp2 = srv.latest_setpoint()
    assert (sp2.north_m, sp2.east_m, sp2.depth_m, sp2.yaw_rad) == (1.5, 2.5, 3.5, -1.0)
    assert sp2.vn_mps is None and sp2.yaw_rate_rad_s is None


def test_daemon_api_mission_progress_params(inproc):
    srv, v, g = inproc
    assert srv.gcs_heartbeat_age() is not None and srv.gcs_heartbeat_age() < 2.0
    v0 = srv.mission_version
    with MissionClient(f"udpout:127.0.0.1:{srv.local_port}", timeout_s=0.5) as c:
        c.upload(mm.Mission((mm.change_speed(2.0), mm.waypoint(10, 0, 5, 0), mm.waypoint(10, 10, 6, 3),
                             mm.return_to_launch())))
    am = srv.active_mission()
    assert am.version > v0 and len(am.mission) == 4
    assert [(w.north_m, w.east_m, w.depth_m, w.acceptance_radius_m, w.speed_mps, w.seq) for w in am.waypoints] == [
        (10, 0, 5, 4.0, 2.0, 1), (10, 10, 6, 3.0, 2.0, 2), (0, 0, 0, 4.0, 2.0, 3)]
    # a parameter the waypoints depend on changes: new version, new default radius
    seen = []
    unsub = srv.params.subscribe(lambda n, val: seen.append((n, val)))
    g.mav.param_set_send(1, 1, b"GUI_ACC_RAD", 6.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert g.recv("PARAM_VALUE", 2, lambda m: m.param_id == "GUI_ACC_RAD").param_value == 6.0
    unsub()
    assert seen == [("GUI_ACC_RAD", 6.0)] and srv.params.get("GUI_ACC_RAD") == 6.0
    am2 = srv.active_mission()
    assert am2.version == am.version and am2.revision > am.revision  # same mission, new waypoints
    assert srv.waypoints()[0].acceptance_radius_m == 6.0
    # progress reporting
    srv.set_current(2)
    assert g.recv("MISSION_CURRENT", 2, lambda m: m.seq == 2) is not None
    srv.item_reached(1)
    assert g.recv("MISSION_ITEM_REACHED", 2).seq == 1
    srv.statustext("depth hold engaged")
    assert g.recv("STATUSTEXT", 2, lambda m: m.text == "depth hold engaged") is not None
    # a GCS set-current shows up as a request for the daemon
    n0, _ = srv.current_request()
    g.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    assert srv.current_request() == (n0 + 1, 3)


def _daemon_reads(srv):
    """Everything the control loop reads from the MAVLink server each tick."""
    return (srv.active_mission().waypoints, srv.latest_setpoint(), srv.setpoint_age(), srv.params.get("CTL_D0"),
            srv.gcs_heartbeat_age())


def test_control_loop_never_waits_on_mavlink(inproc):
    """No read of the control loop can wait on the MAVLink side: each one completes while another
    thread holds every lock the server and its parameter store have (a read that took one would
    wait until the timeout), and a loop reading them throughout a GCS process's upload and download
    of 1000 items sees the new mission arrive whole. No wall-clock bound (those belong in auv-bench:
    this test once asserted 5 ms and failed under load)."""
    import subprocess
    import sys

    srv, _, _ = inproc
    locks = [srv._lock, srv._send_lock, srv.params._lock]
    for lock in locks:
        lock.acquire()
    try:
        done = threading.Event()
        reader = threading.Thread(target=lambda: (_daemon_reads(srv), done.set()), daemon=True)
        reader.start()
        assert done.wait(10.0), "a control-loop read waited on a lock the MAVLink side holds"
    finally:
        for lock in locks:
            lock.release()

    seen, stop = [], threading.Event()

    def loop():
        while not stop.is_set():
            _daemon_reads(srv)
            seen.append(len(srv.active_mission().mission))
            time.sleep(0.01)

    t = threading.Thread(target=loop)
    t.start()
    code = (f"from mission.client import MissionClient\nfrom mission import model as mm\n"
            f"with MissionClient('udpout:127.0.0.1:{srv.local_port}') as c:\n"
            f"    c.upload(mm.Mission(tuple(mm.waypoint(i, i, 1) for i in range(1000))))\n"
            f"    assert len(c.download()) == 1000\n")
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    finally:
        stop.set()
        t.join()
    assert r.returncode == 0, r.stderr
    assert len(srv.active_mission().mission) == 1000
    # the loop saw the old mission, then the new one whole: never a partly uploaded list
    assert set(seen) <= {seen[0], 1000} and seen[-1] == 1000, sorted(set(seen))


def test_decode_mode():
    assert decode_mode(1, 4, 4) == VehicleMode.MISSION
    assert decode_mode(1, 4, 3) == VehicleMode.HOLD
    assert decode_mode(1, 6, 0) == VehicleMode.OFFBOARD
    assert decode_mode(1, VehicleMode.RETURN.custom_mode, 0) == VehicleMode.RETURN
    assert decode_mode(1 | 128, 4, 4) == VehicleMode.MISSION
    assert decode_mode(mavlink.MAV_MODE_FLAG_AUTO_ENABLED, 0, 0) == VehicleMode.MISSION
    assert decode_mode(1, 99, 0) is None and decode_mode(math.nan, 0, 0) is None


def test_arm_refused_without_navigation(tmp_path):
    v = StandaloneVehicle(None, nav_valid=False)
    srv = MavlinkServer(v, ServerConfig(connect="udpin:127.0.0.1:0", state_dir=tmp_path)).start()
    g = Gcs(f"udpout:127.0.0.1:{srv.local_port}", sysid=43)
    try:
        g.connect()
        ack = g.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and not v.armed
        assert g.recv("ATTITUDE", 0.5) is None  # no state: no attitude/position telemetry
        ss = g.recv("SYS_STATUS", 2)
        assert not ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_AHRS
    finally:
        g.close()
        srv.stop()


def test_server_config_from_mapping(tmp_path):
    (tmp_path / "k").write_text("pass phrase")
    cfg = ServerConfig.from_mapping({"connect": "udpin:127.0.0.1:14551", "state_dir": str(tmp_path),
                                     "origin": {"lat": 43.1, "lon": 5.2}, "max_items": 2000,
                                     "signing_key_file": str(tmp_path / "k")})
    assert cfg.origin == mm.Origin(43.1, 5.2, 0.0) and cfg.max_items == 2000 and len(cfg.signing_key) == 32
    with pytest.raises(ValueError, match="unknown"):
        ServerConfig.from_mapping({"conect": "x"})


def test_refuses_non_loopback_by_default(tmp_path):
    srv = MavlinkServer(StandaloneVehicle(), ServerConfig(connect="udpin:0.0.0.0:14550", state_dir=tmp_path))
    with pytest.raises(ValueError, match="127.0.0.1"):
        srv.start()
