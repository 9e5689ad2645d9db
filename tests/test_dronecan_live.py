"""The daemon with ``can.actuator_protocol: dronecan`` against a ``dronecan`` ESC/servo node in another process.

The daemon (its own process) and the test (nav source + the peer node) meet on the loopback
socketcand hub (a third process). One run walks through: disarmed (zeros at the control rate,
ArrayCommand at 50 Hz, NodeStatus, GetNodeInfo, SafetyState), armed, disarm (zeros within a control
period), a silent ESC (the actuator failsafe within its timeout, named over MAVLink), shutdown.
"""

from __future__ import annotations

import os
import signal
import time

import can
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from autopilot.links.can.dronecan.peer import FakeActuatorNodes  # noqa: E402
from autopilot.links.can.hub import start_hub_process  # noqa: E402
from autopilot.links.mavlink import esc as mav_esc  # noqa: E402,F401 - registers ESC_INFO / ESC_STATUS
from autopilot.sim.sil import free_udp_port  # noqa: E402
from tests.daemon_support import ground_station, start_daemon  # noqa: E402
from tests.dronecan_support import N_FINS, VehicleSide, layout_with_fins, rate_hz, wait_until  # noqa: E402

N_ESCS = 5
ESC_TIMEOUT_S = 0.3


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


def _command(c, cmd, *params):
    c.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0] * (7 - len(params))))
    return c.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)


def _nonzero(r) -> bool:
    return any(r.values)


def test_daemon_drives_a_dronecan_esc_and_servo_node(tmp_path, hub):
    port = free_udp_port()
    peer_bus = can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=hub.port)
    peer = FakeActuatorNodes(peer_bus, N_ESCS)
    # surging at 1 m/s: HOLD brakes, so the armed commands are not zero
    side = VehicleSide(hub.bus_config(), peer, state=(0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    side.start()
    extra = {"can": hub.bus_config() | {"log": None, "actuator_protocol": "dronecan",
                                        "dronecan": {"esc_timeout_s": ESC_TIMEOUT_S}},
             "actuators": layout_with_fins(), "failsafe": {"actuator_fault": "zero"},
             "logging": {"mcap": str(tmp_path / "flight.mcap")}}
    proc = start_daemon(tmp_path, hub, port, extra)
    try:
        c = ground_station(port)
        # --- disarmed: zeros every control tick, fins at 50 Hz, the node's own status ---------------
        assert wait_until(lambda: rate_hz(peer.raw, 1.0) > 80, 10.0), "no RawCommand stream"
        time.sleep(1.0)
        raw_hz, fin_hz = rate_hz(peer.raw, 1.0), rate_hz(peer.arrays, 1.0)
        assert 75 <= raw_hz <= 125 and 30 <= fin_hz <= 70, (raw_hz, fin_hz)  # 100 Hz and 50 Hz
        last = peer.raw[-1]
        assert last.values == (0,) * N_ESCS and (last.source, last.priority) == (10, 7)
        assert peer.arrays[-1].values == tuple((j + 1, 0, 0.0) for j in range(N_FINS))
        assert peer.arrays[-1].priority == 8
        uptime, health, mode = peer.node_status[10][-1].values
        assert mode == 0 and health == 0  # OPERATIONAL (nav is valid), OK
        assert peer.safety[-1].values == 255 and peer.arming[-1].values == 0
        info = peer.request_node_info(10)
        assert info is not None and info.name.decode() == "org.auv.autopilot"
        assert len(bytes(info.hardware_version.unique_id)) == 16
        # MAVLink: the ESC feedback as QGroundControl reads it
        st = c.recv_match(type="ESC_STATUS", blocking=True, timeout=3)
        inf = c.recv_match(type="ESC_INFO", blocking=True, timeout=3)
        assert st is not None and inf is not None
        assert inf.count == N_ESCS and inf.connection_type == mav_esc.ESC_CONNECTION_TYPE_CAN
        assert list(st.voltage[:4]) == [48.0] * 4

        # --- armed: commands flow; disarm: zero within one control period ------------------------
        assert _command(c, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        assert wait_until(lambda: _nonzero(peer.raw[-1]), 3.0), "armed, braking: no thrust commanded"
        assert wait_until(lambda: peer.arming[-1].values == 255, 2.0)
        ack = _command(c, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        t_ack = time.time()  # the hub stamps each frame with its wall-clock time of arrival
        assert ack.result == 0
        time.sleep(0.3)
        after = [r for r in list(peer.raw) if r.t_bus > t_ack]
        assert len(after) > 10
        late = [r for r in after if _nonzero(r)]
        # the request is applied in the next tick: at most the tick under way sends one more
        assert len(late) <= 1, f"{len(late)} non-zero commands sent after the disarm was acknowledged"

        # --- a silent ESC trips the actuator failsafe within its timeout -------------------------
        assert _command(c, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        assert wait_until(lambda: _nonzero(peer.raw[-1]), 3.0)
        t_silent = time.time()
        peer.silent.add(2)
        assert wait_until(lambda: not _nonzero(peer.raw[-1]) and peer.raw[-1].t_bus > t_silent, 3.0)
        first_zero = next(r.t_bus for r in list(peer.raw) if r.t_bus > t_silent and not _nonzero(r))
        delay = first_zero - t_silent
        # never before the timeout (less the last status's age, one 50 Hz period); after it, at most the
        # bus hops and a late tick or two of a loaded machine
        assert ESC_TIMEOUT_S - 0.05 <= delay <= ESC_TIMEOUT_S + 0.5, delay
        texts = []
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not any("ESC 2" in t for t in texts):
            m = c.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if m is not None:
                texts.append(m.text)
        assert any("ESC 2" in t for t in texts), texts
        assert wait_until(lambda: (c.recv_match(type="ESC_INFO", blocking=True, timeout=1) or inf).info == 0b1011, 5)

        # --- shutdown: zeros, safety on, OFFLINE ---------------------------------------------------
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert wait_until(lambda: peer.node_status[10][-1].values[2] == 7, 2.0)  # MODE_OFFLINE
        assert peer.safety[-1].values == 0 and peer.arming[-1].values == 0 and not _nonzero(peer.raw[-1])
        assert side.error is None, side.error
        assert peer.transfer_errors == 0  # dronecan refused nothing the daemon sent
        # the daemon's MCAP log has the ESC feedback: all online at 48 V, then ESC 2 offline
        from autopilot.logs.mcap_live import read_unfinished

        esc_log = [msg for topic, _, msg in read_unfinished(tmp_path / "flight.mcap") if topic == "/daemon/esc"]
        assert esc_log and any(all(e[f"online_{i}"] for i in range(N_ESCS)) and e["voltage_0"] == 48.0
                               for e in esc_log)
        assert not esc_log[-1]["online_2"] and esc_log[-1]["online_1"]
        servo_log = [msg for topic, _, msg in read_unfinished(tmp_path / "flight.mcap") if topic == "/daemon/servos"]
        assert servo_log and all(servo_log[-1][f"servo_online_{j}"] for j in range(N_FINS))
        assert servo_log[-1]["servo_position_0"] == 0.0  # fins at zero: the failsafe zeroed them
    finally:
        side.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        peer.close()
