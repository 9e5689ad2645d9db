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


class LockstepNav:
    """The navigation computer of a lock-step daemon (``loop.clock: lockstep``): nav group ``k`` at
    ``k x period`` with the state ``state_at(k)``, then the daemon's command group echoing ``k``
    before group ``k + 1`` (a slow answer: the group is sent again, as the SIL bridge does)."""

    def __init__(self, bus_config, period_s: float = 0.01):
        from autopilot.links.can.vehicle import CanNavPublisher

        self.pub = CanNavPublisher(bus_config)
        self.period_s = period_s
        self.tick = 0
        self.commands = []  #: the command group answering each tick

    def fly(self, n_ticks: int, state_at, timeout_s: float = 10.0) -> None:
        """``n_ticks`` lock-step periods; AssertionError when the daemon stops answering."""
        for _ in range(n_ticks):
            k = self.tick
            deadline = time.monotonic() + timeout_s
            cmd = None
            while cmd is None:
                assert time.monotonic() < deadline, f"the daemon stopped answering at tick {k}"
                self.pub.send_nav(k, k * self.period_s, state_at(k))
                cmd = self.pub.receive_commands(k, timeout_s=0.5)
            self.commands.append(cmd)
            self.tick += 1

    def close(self) -> None:
        self.pub.close()
