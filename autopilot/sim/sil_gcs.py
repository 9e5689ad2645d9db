"""``auv-sim run --loop daemon --gcs [URL]``: the vehicle's MAVLink forwarded to a ground station of the user's.

Like ArduPilot SITL's ``--out``: beside the SIL's own ground link, a relay in the bridge process
forwards every datagram between the daemon's MAVLink port (a udpin server that serves many ground
stations by source address) and the user's ground station (QGroundControl, MAVProxy, MAVSDK):

* ``udpout:HOST:PORT`` (the default ``udpout:127.0.0.1:14550``, where QGroundControl and
  ``mavproxy.py --master udpin:127.0.0.1:14550`` listen): the relay sends to it;
* ``udpin:HOST:PORT``: the relay listens there, the ground station sends first
  (``mavproxy.py --master udpout:HOST:PORT``).

The daemon sends its telemetry to the addresses that sent a GCS heartbeat, and a listening ground
station says nothing before it has heard the vehicle; so while the user's ground station is silent
the relay sends the daemon a GCS heartbeat of its own once per second (system 255, component
:data:`RELAY_COMPONENT`), which also keeps the ground link alive (``--fault cut_gcs`` is refused
with ``--gcs``).
"""

from __future__ import annotations

import select
import socket
import threading
import time

from autopilot.core.params import ConfigError

DEFAULT_URL = "udpout:127.0.0.1:14550"
RELAY_COMPONENT = 191  #: the relay's own heartbeats (the SIL's ground station is 255:190)
PRIME_PERIOD_S = 1.0  #: heartbeat period while the user's ground station is silent [s]
SILENT_AFTER_S = 3.0  #: the user's ground station counts as silent after this long [s]


def parse_gcs_url(url: str) -> tuple[str, str, int]:
    """``udpout:HOST:PORT`` or ``udpin:HOST:PORT`` -> (mode, host, port); a ConfigError names the problem."""
    mode, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if mode not in ("udpout", "udpin") or not host:
        raise ConfigError(f"--gcs {url!r}: expected udpout:HOST:PORT or udpin:HOST:PORT (e.g. {DEFAULT_URL})")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not (0 < number < 65536):
        raise ConfigError(f"--gcs {url!r}: PORT must be an integer in 1-65535")
    return mode, host, number


def connect_hint(url: str) -> str:
    """What the user runs to attach to ``url`` (the relay's side is the opposite one)."""
    mode, host, port = parse_gcs_url(url)
    other = "udpin" if mode == "udpout" else "udpout"
    return f"mavproxy.py --master {other}:{host}:{port}  (QGroundControl: UDP port {port})"


class GcsRelay:
    """Forwards datagrams between the daemon at 127.0.0.1:``daemon_port`` and the ground station at ``url``."""

    def __init__(self, daemon_port: int, url: str = DEFAULT_URL):
        from mission.mavlink2 import mavlink

        mode, host, port = parse_gcs_url(url)
        self.url, self.mode = url, mode
        self.vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle.bind(("127.0.0.1", 0))
        self.vehicle.connect(("127.0.0.1", daemon_port))
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if mode == "udpin":
            self.gcs.bind((host, port))
            self._gcs_address = None  # learned from its first datagram
        else:
            self._gcs_address = (host, port)
        self._mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=RELAY_COMPONENT)
        self._heartbeat = self._mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.forwarded = {"to_gcs": 0, "to_vehicle": 0}
        self._heard_gcs = -float("inf")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-relay", daemon=True)

    def start(self) -> "GcsRelay":
        self._thread.start()
        return self

    def _run(self) -> None:
        last_prime = -float("inf")
        while not self._stop.is_set():
            now = time.monotonic()
            if now - self._heard_gcs > SILENT_AFTER_S and now - last_prime >= PRIME_PERIOD_S:
                self._send(self.vehicle.send, self._heartbeat.pack(self._mav))
                last_prime = now
            ready, _, _ = select.select([self.vehicle, self.gcs], [], [], 0.2)
            for sock in ready:
                self._forward(sock)

    def _forward(self, sock) -> None:
        try:
            data, address = sock.recvfrom(65535)
        except OSError:  # e.g. ICMP port unreachable from a ground station not yet listening
            return
        if sock is self.vehicle:
            if self._gcs_address is not None:
                # counted before it leaves: whoever receives it may look at the count at once
                self.forwarded["to_gcs"] += 1
                self._send(lambda d: self.gcs.sendto(d, self._gcs_address), data)
            return
        self._heard_gcs = time.monotonic()
        if self.mode == "udpin":  # reply where the ground station is now
            self._gcs_address = address
        self.forwarded["to_vehicle"] += 1
        self._send(self.vehicle.send, data)

    @staticmethod
    def _send(fn, data: bytes) -> None:
        try:
            fn(data)
        except OSError:  # nobody listening (yet): UDP, the next datagram tries again
            pass

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.vehicle.close()
        self.gcs.close()
