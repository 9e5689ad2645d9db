"""Mode changes from real ground stations: never a change of the arming state (issue 14, defect 1).

The daemon runs as a process with a navigation source on a loopback CAN hub, so it can arm; MAVProxy
drives it as a user would (``arm throttle``, ``mode ACRO``, ``mode GUIDED``, ``mode AUTO``), and a
raw pymavlink ground station watches the vehicle's HEARTBEAT for the armed flag and the mode.
"""

from __future__ import annotations

import subprocess
import threading
import time

import pytest
import yaml

from autopilot.links.can.hub import start_hub_process
from autopilot.links.can.vehicle import CanNavPublisher
from autopilot.links.mavlink.server import decode_mode
from autopilot.links.mavlink.vehicle import VehicleMode
from autopilot.sim.sil import daemon_command, free_udp_port
from mission import formats
from tests.mavlink_fixtures import Gcs, mavlink
from tests.ci_required import needs_mavproxy
from tests.test_mavlink_mavproxy import ORIGIN, MavProxy, global_box

NAV_STATE = (0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # at rest, 5 m deep


class NavSource:
    """Sends a valid nav group at 50 Hz (the vehicle's navigation), so the daemon can arm."""

    def __init__(self, bus_config):
        self.pub = CanNavPublisher(bus_config)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        t0, tick = time.monotonic(), 0
        while not self._stop.wait(0.02):
            self.pub.send_nav(tick, time.monotonic() - t0, NAV_STATE)
            tick += 1

    def close(self):
        self._stop.set()
        self._thread.join(2)
        self.pub.close()


@pytest.fixture
def daemon(tmp_path):
    hub = start_hub_process()
    nav = NavSource(hub.bus_config())
    port = free_udp_port()
    cfg = {"mavlink": {"connect": f"udpin:127.0.0.1:{port}"}, "can": hub.bus_config(),
           "state_dir": str(tmp_path / "state"), "origin": {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    proc = subprocess.Popen(daemon_command() + ["--config", str(tmp_path / "c.yaml")], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        yield f"udpout:127.0.0.1:{port}"
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        nav.close()
        hub.stop()


def _heartbeats(watch: Gcs, seconds: float) -> list:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        watch.heartbeat()
        out += watch.collect(["HEARTBEAT"], min(0.3, max(0.01, end - time.monotonic())))
    return out


def _armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


@needs_mavproxy
def test_mavproxy_modes_never_disarm_and_auto_guided_work(daemon, tmp_path):
    formats.save(global_box(), tmp_path / "box.txt")
    watch = Gcs(daemon, sysid=201)
    watch.connect(20)
    mp = MavProxy(daemon, tmp_path)
    try:
        mp.expect("Detected vehicle 1:1", 20)
        mp.send("wp load box.txt")
        mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        for _ in range(20):  # the daemon arms once it has a fresh nav state
            mp.send("arm throttle")
            if "ACCEPTED" in mp.expect("COMPONENT_ARM_DISARM:"):
                break
            time.sleep(0.3)
        assert any(_armed(h) for h in _heartbeats(watch, 1.5))
        for unknown in ("ACRO", "STABILIZE", "MANUAL", "CIRCLE"):
            mp.send(f"mode {unknown}")
            line = mp.expect("Got COMMAND_ACK: DO_SET_MODE:")
            assert "DENIED" in line or "UNSUPPORTED" in line, (unknown, line)
        hbs = _heartbeats(watch, 1.5)
        assert hbs and all(_armed(h) for h in hbs), [h.base_mode for h in hbs]
        mp.send("mode GUIDED")
        assert "ACCEPTED" in mp.expect("Got COMMAND_ACK: DO_SET_MODE:")
        assert any(h.custom_mode == VehicleMode.OFFBOARD.custom_mode and _armed(h) for h in _heartbeats(watch, 1.0))
        mp.send("mode AUTO")
        assert "ACCEPTED" in mp.expect("Got COMMAND_ACK: DO_SET_MODE:")
        assert any(h.custom_mode == VehicleMode.MISSION.custom_mode and _armed(h) for h in _heartbeats(watch, 1.5))
    finally:
        mp.close()
        watch.close()


def test_decode_mode_maps_ardusub_numbers_and_refuses_the_rest():
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    # MAVProxy sends the ArduSub number of the mode it knows for a submarine, sub mode 0
    assert decode_mode(custom, 3, 0) == VehicleMode.MISSION      # AUTO
    assert decode_mode(custom, 4, 0) == VehicleMode.OFFBOARD     # GUIDED
    assert decode_mode(custom, 9, 0) == VehicleMode.SURFACE      # SURFACE
    assert decode_mode(custom, 16, 0) == VehicleMode.HOLD        # POSHOLD
    for unknown in (0, 1, 2, 7, 19, 20, 21, 99, 255):             # STABILIZE, ACRO, ALT_HOLD, CIRCLE, MANUAL, ...
        assert decode_mode(custom, unknown, 0) is None, unknown
    # PX4's (main, sub) as MAVSDK sends it, and our HEARTBEAT encoding, stay as they were
    assert decode_mode(custom | 128, 4, 4) == VehicleMode.MISSION
    assert decode_mode(custom, 4, 3) == VehicleMode.HOLD
    assert decode_mode(custom, 4, 9) is None
    assert decode_mode(custom, VehicleMode.IDLE.custom_mode, 0) == VehicleMode.IDLE
    assert decode_mode(custom, VehicleMode.HOLD.custom_mode | 5, 0) is None  # stray low bits: not ours
    assert decode_mode(custom, -4, 0) is None and decode_mode(custom, 2.0 ** 40, 0) is None
