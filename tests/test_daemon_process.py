"""The daemon as a process: no vehicle on the bus, MAVLink served, clean shutdown, restart."""

import os
import signal
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from autopilot.links.can.hub import start_hub_process  # noqa: E402
from autopilot.links.can.vehicle import CanNavPublisher  # noqa: E402
from autopilot.sim.sil import free_udp_port, mission_command  # noqa: E402
from tests.daemon_support import ground_station as gcs  # noqa: E402
from tests.daemon_support import start_daemon as _start_daemon  # noqa: E402

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "mission", "examples", "box.yaml")


def start_daemon(tmp_path, hub, port, extra=None):
    return _start_daemon(tmp_path, hub, port, extra, bus_log=True)


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


def command(c, cmd, *params):
    c.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0] * (7 - len(params))))
    return c.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)


def test_no_vehicle_serves_mavlink_stays_disarmed_and_shuts_down_cleanly(tmp_path, hub):
    port = free_udp_port()
    pub = CanNavPublisher(hub.bus_config())  # a listener on the bus: sees commands and status
    proc = start_daemon(tmp_path, hub, port)
    try:
        c = gcs(port)
        hb = c.first_heartbeat
        assert hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
        assert not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        ack = command(c, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # no nav data: stays disarmed
        # a mission can be uploaded while disarmed, with no vehicle on the bus
        up = subprocess.run(mission_command() + ["upload", EXAMPLE, "--connect", f"udpout:127.0.0.1:{port}", "-q"],
                            capture_output=True, text=True, timeout=60)
        assert up.returncode == 0, up.stderr
        time.sleep(0.3)
        pub.poll()
        status = pub.latest_status()
        assert status is not None and not status.armed and status.faults & 0x0001  # nav stale, reported
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert "zero commands sent" in out
        pub.poll()
        last = pub.latest_commands()
        assert last is not None and not last.enable and not any(last.thrusts)
        # every run leaves a candump bus log in the state directory (can.log: auto)
        logs = list((tmp_path / "state" / "logs").glob("can-*.log"))
        assert len(logs) == 1 and " 080#" in logs[0].read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
        pub.close()
    # restart: the mission and a parameter set over MAVLink persist
    proc = start_daemon(tmp_path, hub, port)
    try:
        c = gcs(port)
        c.mav.param_set_send(1, 1, b"GUI_LOOKAHEAD", 9.5, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        v = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert v is not None and abs(v.param_value - 9.5) < 1e-6
        dl = subprocess.run(mission_command() + ["download", "--connect", f"udpout:127.0.0.1:{port}", "-q",
                                                 "-o", str(tmp_path / "back.yaml")],
                            capture_output=True, text=True, timeout=60)
        assert dl.returncode == 0, dl.stderr
        from mission import formats

        assert formats.load(tmp_path / "back.yaml").items == formats.load(EXAMPLE).items
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)
    assert proc.returncode == 0
    proc = start_daemon(tmp_path, hub, port)
    try:
        c = gcs(port)
        c.mav.param_request_read_send(1, 1, b"GUI_LOOKAHEAD", -1)
        v = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert v is not None and abs(v.param_value - 9.5) < 1e-6  # persisted, wins over the file
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)


def test_python_m_autopilot_is_the_same_daemon():
    p = subprocess.run([sys.executable, "-m", "autopilot", "--print-config"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0 and "failsafe:" in p.stdout and "rate_hz: 100.0" in p.stdout


def test_a_bus_that_goes_away_is_logged_and_the_daemon_keeps_serving(tmp_path):
    hub = start_hub_process()
    port = free_udp_port()
    proc = start_daemon(tmp_path, hub, port)
    try:
        c = gcs(port)
        hub.proc.kill()  # the socketcand server dies under the running daemon
        hub.proc.wait()
        time.sleep(1.0)
        while c.recv_match(blocking=False) is not None:
            pass  # what was sent before
        c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=3) is not None  # MAVLink goes on
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert "CAN bus receive failed" in out
    finally:
        if proc.poll() is None:
            proc.kill()
        hub.stop()
