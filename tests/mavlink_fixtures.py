"""Shared helpers for the MAVLink tests: a real server process and a raw pymavlink ground station.

Everything binds 127.0.0.1 only; servers bind port 0 and report the port they got.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class ServerProcess:
    """``python -m autopilot.links.mavlink`` in a subprocess (the standalone vehicle)."""

    def __init__(self, state_dir: Path, transport: str = "udpin", port: int = 0, extra: list[str] = ()):
        self.state_dir = Path(state_dir)
        self.transport = transport
        self.extra = list(extra)
        self.port = port
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 15.0) -> "ServerProcess":
        cmd = [sys.executable, "-m", "autopilot.links.mavlink", "--connect",
               f"{self.transport}:127.0.0.1:{self.port}", "--state-dir", str(self.state_dir), *self.extra]
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                     text=True, env=env, cwd=str(REPO))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            if line.startswith("READY"):
                self.port = int(line.rsplit("port=", 1)[1])
                return self
        err = self.proc.stderr.read() if self.proc.poll() is not None else ""
        self.stop()
        raise RuntimeError(f"server did not start: {err[-2000:]}")

    @property
    def url(self) -> str:
        """The client-side connection string."""
        return f"{'udpout' if self.transport == 'udpin' else 'tcp'}:127.0.0.1:{self.port}"

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        for f in (self.proc.stdout, self.proc.stderr):
            if f:
                f.close()
        self.proc = None

    def kill9(self) -> None:
        assert self.proc is not None
        self.proc.kill()
        self.proc.wait(5)
        self.stop()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


class Gcs:
    """A raw pymavlink ground station (for the protocol details the high-level client hides)."""

    def __init__(self, url: str, sysid: int = 250, compid: int = 190, signing_key: bytes | None = None):
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid)
        self.conn.mav.robust_parsing = True
        self.mav = self.conn.mav
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
        self.last_heartbeat = None  #: a station that never connected sends none (a stranger)

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.last_heartbeat = time.monotonic()

    def connect(self, timeout: float = 5.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.heartbeat()
            m = self.recv(["HEARTBEAT", "ATTITUDE", "SYS_STATUS", "MISSION_CURRENT"], 0.5)
            if m is not None:
                return m
        raise AssertionError("no vehicle heartbeat")

    def recv(self, types, timeout: float = 2.0, cond=None):
        if isinstance(types, str):
            types = [types]
        end = time.monotonic() + timeout
        while True:
            m = self.conn.recv_msg()
            if m is None:
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self.conn.select(min(0.05, left))
                continue
            if m.get_type() in types and m.get_srcSystem() == 1 and (cond is None or cond(m)):
                return m

    def collect(self, types, duration: float) -> list:
        out = []
        end = time.monotonic() + duration
        while time.monotonic() < end:
            m = self.recv(types, end - time.monotonic())
            if m is not None:
                out.append(m)
        return out

    def command(self, cmd: int, *params: float, timeout: float = 2.0):
        p = list(params) + [0.0] * (7 - len(params))
        if self.last_heartbeat is not None and time.monotonic() - self.last_heartbeat > 1.0:
            self.heartbeat()  # a ground station stays one (the vehicle obeys those heard within FS_GCS_TMO)
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        me = self.mav.srcSystem
        return self.recv("COMMAND_ACK", timeout, lambda m: m.command == cmd and m.target_system in (0, me))

    def close(self) -> None:
        self.conn.close()


def read_state_mission(state_dir: Path):
    from mission.model import Mission
    import json

    p = Path(state_dir) / "mission.json"
    return Mission.from_json(json.loads(p.read_text())) if p.exists() else Mission(())
