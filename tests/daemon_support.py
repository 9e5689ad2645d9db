"""The real daemon as a process, for the tests that start, kill and restart it: its config (a
loopback CAN hub, MAVLink udpin on a local UDP port, a state directory under ``tmp_path``) and a
ground station that has heard its HEARTBEAT."""

from __future__ import annotations

import os
import subprocess
import time

import yaml

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from autopilot.sim.sil import daemon_command  # noqa: E402


def start_daemon(tmp_path, hub, port: int, extra: dict | None = None, bus_log: bool = False) -> subprocess.Popen:
    """``auv-autopilot`` on ``hub`` with MAVLink on udpin ``port`` and its state in ``tmp_path/state``;
    ``extra`` adds or replaces top-level config sections; ``bus_log``: keep the daemon's CAN log."""
    can = hub.bus_config() if bus_log else hub.bus_config() | {"log": None}
    cfg = {"mavlink": {"connect": f"udpin:127.0.0.1:{port}"}, "can": can,
           "state_dir": str(tmp_path / "state")} | (extra or {})
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    return subprocess.Popen(daemon_command() + ["--config", str(tmp_path / "c.yaml")], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def ground_station(port: int, timeout_s: float = 20.0):
    """A pymavlink ground station that has heard the daemon's HEARTBEAT (it keeps announcing itself
    until then); ``first_heartbeat`` is that HEARTBEAT."""
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None:
            c.first_heartbeat = hb
            return c
    raise AssertionError("the daemon never sent a HEARTBEAT")
