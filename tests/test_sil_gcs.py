"""``auv-sim run --loop daemon --realtime --gcs URL``: a real MAVProxy attached through ``--gcs`` sees the
vehicle, its mission and its position while the SIL runs (issue 12 part 6)."""

from __future__ import annotations

import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from autopilot.core.params import ConfigError
from autopilot.sim.sil import free_udp_port
from autopilot.sim.sil_gcs import connect_hint, parse_gcs_url

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

from tests.ci_required import MAVPROXY, needs_mavproxy, require_mavproxy
BOX = Path(__file__).resolve().parents[1] / "mission" / "examples" / "box.yaml"


class Lines:
    """A process's output lines, read by a thread, waited for by pattern."""

    def __init__(self, stream):
        self.q: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=lambda: [self.q.put(line) for line in stream], daemon=True).start()

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.q.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            m = re.search(pattern, line)
            if m:
                return m
        raise AssertionError(f"no {pattern!r} within {timeout_s} s; got:\n{''.join(self.seen[-40:])}")


@needs_mavproxy
def test_mavproxy_through_gcs_sees_vehicle_mission_and_position(tmp_path):
    require_mavproxy()
    port = free_udp_port()
    sil = subprocess.Popen([sys.executable, "-m", "autopilot.sim.cli", "run", "--loop", "daemon", "--realtime",
                            "--mission", str(BOX), "--duration", "45", "--gcs", f"udpout:127.0.0.1:{port}",
                            "--out", str(tmp_path / "run"), "--no-plot", "--no-mcap"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    mavproxy = None
    try:
        sil_out = Lines(sil.stdout)
        sil_out.wait_for(rf"attach with mavproxy\.py --master udpin:127\.0\.0\.1:{port}", 60)
        mavproxy = subprocess.Popen([str(MAVPROXY), "--master", f"udpin:127.0.0.1:{port}", "--state-basedir",
                                     str(tmp_path / "mavproxy"), "--aircraft", "sil"],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True, bufsize=1, cwd=tmp_path)
        gcs = Lines(mavproxy.stdout)
        gcs.wait_for(r"Detected vehicle 1:1", 60)  # its heartbeat
        gcs.wait_for(r"mission started", 60)  # the SIL's own ground link started it: we see its STATUSTEXT
        mavproxy.stdin.write("wp list\n")
        mavproxy.stdin.flush()
        n = int(gcs.wait_for(r"Saved (\d+) waypoints", 30).group(1))
        assert n == 6  # the mission's 4 waypoints, the home item and the return (box.yaml)
        north = []  # GLOBAL_POSITION_INT.lat [1e-7 deg, about 1.1 cm] as MAVProxy shows it, every 2 s
        for _ in range(20):
            mavproxy.stdin.write("status GLOBAL_POSITION_INT\n")
            mavproxy.stdin.flush()
            north.append(int(gcs.wait_for(r"GLOBAL_POSITION_INT \{.*lat : (-?\d+)", 30).group(1)))
            if north[-1] > 100:
                break
            time.sleep(2.0)
        assert north[-1] > 100, north  # the vehicle is seen moving north along the box's first leg (> 1 m)
    finally:
        if mavproxy is not None:
            mavproxy.kill()
            mavproxy.wait()
    # 45 s of the box: stopped by its duration before the mission completed, which auv-sim says (exit 3)
    assert sil.wait(120) == 3


def test_gcs_urls_are_checked_and_explained():
    assert parse_gcs_url("udpout:127.0.0.1:14550") == ("udpout", "127.0.0.1", 14550)
    assert "--master udpout:0.0.0.0:14560" in connect_hint("udpin:0.0.0.0:14560")
    for bad in ("tcp:127.0.0.1:5760", "udpout:127.0.0.1", "udpout:127.0.0.1:99999", "udpout::14550"):
        with pytest.raises(ConfigError, match="--gcs"):
            parse_gcs_url(bad)


def test_gcs_with_a_cut_ground_link_is_refused(tmp_path):
    p = subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", "--loop", "daemon", "--scenario", "line",
                        "--gcs", "--fault", "cut_gcs@1", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and "cut_gcs" in p.stderr


def test_relay_udpin_primes_the_daemon_and_forwards_both_ways():
    """The relay between a UDP socket standing for the daemon's port and a pymavlink ground station that
    connects to the relay's udpin address (``mavproxy.py --master udpout:...``)."""
    import socket

    from mission.mavlink2 import mavlink, mavutil

    from autopilot.sim.sil_gcs import RELAY_COMPONENT, GcsRelay

    daemon = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    daemon.bind(("127.0.0.1", 0))
    daemon.settimeout(5.0)
    port = free_udp_port()
    relay = GcsRelay(daemon.getsockname()[1], f"udpin:127.0.0.1:{port}").start()
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=1)
    try:
        parser = mavlink.MAVLink(None)
        data, relay_address = daemon.recvfrom(65535)  # the relay's own GCS heartbeat, before anyone spoke
        prime = parser.parse_char(data)
        assert prime.get_type() == "HEARTBEAT" and prime.get_srcComponent() == RELAY_COMPONENT
        gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        while True:  # the ground station's heartbeat reaches the daemon through the relay
            msg = parser.parse_char(daemon.recvfrom(65535)[0])
            if msg is not None and msg.get_srcComponent() == 1:
                break
        vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        daemon.sendto(vehicle.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
                      .pack(vehicle), relay_address)
        got = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5.0)
        assert got is not None and got.type == mavlink.MAV_TYPE_SUBMARINE  # and the vehicle's reaches the GCS
        assert relay.forwarded["to_gcs"] >= 1 and relay.forwarded["to_vehicle"] >= 1
    finally:
        relay.close()
        gcs.close()
        daemon.close()
