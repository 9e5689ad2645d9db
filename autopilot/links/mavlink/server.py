"""MAVLink 2 vehicle side: telemetry, mission protocol, parameters, commands, setpoints.

Threads: one receive thread (blocks on the socket, handles each message at once, so a mission upload
runs as fast as the link) and one timer thread (periodic telemetry, mission-protocol timeouts and
retries). Neither ever waits on the control loop; the daemon never waits on them. State the daemon
reads is published as immutable objects swapped by reference (lock-free reads).

Construction and life cycle::

    server = MavlinkServer(vehicle, ServerConfig(connect="udpin:127.0.0.1:14550", state_dir=DIR))
    server.start()          # opens the link, starts the threads
    ...
    server.stop()           # joins the threads, closes the link

What the daemon reads:

* ``server.active_mission()`` -> :class:`ActiveMission` (``version``, ``revision``, ``mission``,
  ``waypoints``); ``version`` (also ``server.mission_version``) changes when a new mission is accepted
  or the mission is cleared; ``revision`` changes on every new waypoint list, including a recompute of
  the same mission after GUI_CRUISE_SPD or GUI_ACC_RAD changed.
* ``server.current_seq`` / ``server.current_request()``: the item the GCS asked to fly next
  (MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT) and a counter that changes on each such request.
* ``server.latest_setpoint()`` -> :class:`Setpoint` or None; ``server.setpoint_age()`` (s, or None).
* ``server.params`` -> :class:`autopilot.parameters.ParameterStore`.
* ``server.gcs_heartbeat_age()`` -> seconds since the last GCS HEARTBEAT, or None.
* ``server.fence()`` / ``server.rally()``: the other two mission lists.

What the daemon calls: ``server.set_current(seq)`` (now flying item ``seq``: MISSION_CURRENT),
``server.item_reached(seq)`` (MISSION_ITEM_REACHED), ``server.statustext(text, severity)``.
"""

from __future__ import annotations

import collections
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from autopilot import __version__
from autopilot.parameters import ParameterStore, ParamError
from autopilot.links.mavlink import signing, storage
from autopilot.links.mavlink.signing import load_signing_key  # noqa: F401 - part of this module's API
from autopilot.links.mavlink.vehicle import (
    MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, MAV_RESULT_UNSUPPORTED,
    TelemetrySnapshot, VehicleInterface, VehicleMode,
)
from mission import model as mm
from mission.mavlink2 import mavlink, mavutil



# Messages the server can stream, with their default intervals in seconds (0 = only on request).
DEFAULT_INTERVALS: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.2,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.2,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 0.1,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
}
MIN_INTERVAL_S = 0.01   # the timer thread runs at 100 Hz
MAX_INTERVAL_S = 10.0   # a stream asked to be slower is sent at this rate: an interval cannot hide a stream
# The heartbeat may only be set within these bounds [s]: ground stations declare the link lost after a
# few missed 1 Hz heartbeats, and faster than 5 Hz is a flood, not a heartbeat.
HEARTBEAT_INTERVAL_MIN_S, HEARTBEAT_INTERVAL_MAX_S = 0.2, 1.0
PEER_TIMEOUT_S = 15.0  # udpin: a ground station silent this long no longer gets our telemetry

# Replies to one peer (udpin: one source address) are rate limited with token buckets (tokens per
# second, burst): every reply, generous enough for a 1000-item mission at link speed; and the
# STATUSTEXTs that explain a refusal, so that a stream of bad requests cannot turn into a flood.
REPLY_RATE_PER_S, REPLY_BURST = 3000.0, 5000.0
STATUS_RATE_PER_S, STATUS_BURST = 2.0, 5.0

CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)

FTP_OPCODE_NAK = 129
FTP_ERR_FAIL = 1
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_ERR_FILE_NOT_FOUND = 10

# SET_POSITION_TARGET type_mask bits
TM_X, TM_Y, TM_Z = 1, 2, 4
TM_VX, TM_VY, TM_VZ = 8, 16, 32
TM_YAW, TM_YAW_RATE = 1024, 2048

STORE_FILES = storage.STORE_FILES


@dataclass
class ServerConfig:
    connect: str = "udpin:127.0.0.1:14550"
    state_dir: Path | str | None = None
    system_id: int = 1
    component_id: int = 1
    origin: mm.Origin = field(default_factory=mm.Origin)
    max_items: int = 1000
    acceptance_max_m: float = 100.0
    mission_timeout_s: float = 1.5   # the mission protocol's default item timeout
    mission_retries: int = 5
    signing_key: bytes | None = None
    intervals: dict[int, float] = field(default_factory=lambda: dict(DEFAULT_INTERVALS))
    heartbeat_on_new_peer: bool = True
    allow_non_loopback: bool = False  # a vehicle on a real network sets this; tests never do


def _config_from_mapping(cls, d: dict) -> "ServerConfig":
    """ServerConfig from a config mapping (e.g. the daemon's YAML ``mavlink:`` section).

    Keys: connect, state_dir, system_id, component_id, origin {lat, lon, alt}, max_items,
    mission_timeout_s, mission_retries, signing_key_file. Unknown keys are refused."""
    known = {"connect", "state_dir", "system_id", "component_id", "origin", "max_items", "mission_timeout_s",
             "mission_retries", "signing_key_file", "acceptance_max_m", "allow_non_loopback"}
    unknown = set(d) - known
    if unknown:
        raise ValueError(f"mavlink config: unknown keys {sorted(unknown)}")
    kw = {k: d[k] for k in known - {"origin", "signing_key_file"} if k in d}
    if "origin" in d:
        o = d["origin"]
        kw["origin"] = mm.Origin(float(o.get("lat", 0.0)), float(o.get("lon", 0.0)), float(o.get("alt", 0.0)))
    if d.get("signing_key_file"):
        kw["signing_key"] = load_signing_key(d["signing_key_file"])
    cfg = cls(**kw)
    if cfg.max_items < 1:
        raise ValueError("mavlink config: max_items must be at least 1")
    return cfg


ServerConfig.from_mapping = classmethod(_config_from_mapping)


@dataclass(frozen=True)
class ActiveMission:
    """The accepted mission. ``version`` changes only when a new mission is accepted or the mission is
    cleared (start over); ``revision`` also changes when the waypoints are recomputed for new parameter
    values (GUI_CRUISE_SPD, GUI_ACC_RAD) of the same mission (keep the progress, refresh the list)."""

    version: int
    revision: int
    mission: mm.Mission
    waypoints: tuple[mm.Waypoint, ...]


@dataclass(frozen=True)
class Setpoint:
    """A SET_POSITION_TARGET_LOCAL_NED, field by field (None = ignored by type_mask). NED, SI;
    z/depth positive down. ``received_s`` is ``time.monotonic()`` at reception."""

    north_m: float | None
    east_m: float | None
    depth_m: float | None
    vn_mps: float | None
    ve_mps: float | None
    vd_mps: float | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None
    type_mask: int
    time_boot_ms: int
    received_s: float
    source: tuple[int, int]


class _Bucket:
    """A token bucket: ``take()`` is True while the average rate stays under ``rate`` per second."""

    __slots__ = ("rate", "burst", "tokens", "stamp")

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst, self.tokens, self.stamp = rate, burst, burst, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


# Destinations of a message (see MavlinkServer._send): DEFAULT is the requester when sent while handling
# a request (the receive thread), the ground stations otherwise; GROUND is every ground station, plus the
# requester when there is one.
DEFAULT, GROUND = "default", "ground"


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    items: list = field(default_factory=list)
    last_activity: float = 0.0
    retries: int = 0
    legacy: bool = False
    address: Any = None  # udpin: the partner's source address (our requests go there only)


class MavlinkServer:
    """The vehicle side of MAVLink for one link (see module docstring)."""

    def __init__(self, vehicle: VehicleInterface, config: ServerConfig, params: ParameterStore | None = None):
        self.vehicle = vehicle
        self.config = config
        self.state_dir = Path(config.state_dir) if config.state_dir is not None else None
        if self.state_dir is not None:
            self.state_dir.mkdir(parents=True, exist_ok=True)
            storage.remove_stale_temps(self.state_dir, list(STORE_FILES.values())
                                       + [ParameterStore.FILE_NAME, signing.FILE_NAME])
        self._signing_store = signing.SigningTimestamps(self.state_dir)
        self.params = params if params is not None else ParameterStore(self.state_dir)
        self.warnings: list[str] = list(self.params.load_warnings)
        # Damaged state files (moved aside): each ground station that connects is told, loudly.
        self.state_problems: list[storage.CorruptStateFile] = [
            c for c in (getattr(self.params, "corrupt", None),) if c is not None]
        self._lock = threading.RLock()      # mission protocol state
        self._send_lock = threading.Lock()  # pymavlink's encoder is not thread-safe
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.conn: Any = None
        self._t0 = time.monotonic()
        self._lists: dict[int, mm.Mission] = {t: mm.Mission((), t) for t in mm.MISSION_TYPES}
        for t in mm.MISSION_TYPES:
            self._lists[t] = self._load_list(t)
            try:
                mm.validate_mission(self._lists[t], self.limits())
            except mm.ValidationError as e:
                self.warnings.append(f"stored {mm.MISSION_TYPE_NAMES[t]} no longer valid under the current "
                                     f"limits ({e}); kept, re-upload it")
        self._version = 1
        self._revision = 0
        self._active = self._make_active(self._lists[0])
        self._current_seq = 0
        self._current_announced = False
        self._outbox: collections.deque = collections.deque()
        self._current_request = 0
        self._reached: int | None = None
        self._upload: _Upload | None = None
        self._completed: tuple[tuple[int, int], int, int, float] | None = None
        self._downloads: dict[tuple[int, int], mm.Mission] = {}
        self._setpoint: Setpoint | None = None
        self._gcs_heartbeat: float | None = None
        self._gcs_peers: dict[tuple[int, int], float] = {}
        self._gcs_addresses: dict[Any, float] = {}   # udpin: address -> time of its last GCS HEARTBEAT
        self._rx_address: Any = None                 # udpin: where the datagram being parsed came from
        self._rx_ident: int | None = None            # the receive thread (its sends are replies)
        self._tx_addresses: tuple = ()               # udpin: where the message being encoded goes
        self._buffered_first = False
        self._reply_buckets: dict[Any, _Bucket] = {}
        self._status_buckets: dict[Any, _Bucket] = {}
        self._intervals = dict(config.intervals)
        self._next_due: dict[int, float] = {}
        self._last_statustext_reject = 0.0
        self.stats = {"rx": 0, "bad": 0, "tx": 0}
        self._unsub = self.params.subscribe(self._on_param_change)

    # ------------------------------------------------------------------------------- life cycle
    def start(self) -> "MavlinkServer":
        url = self.config.connect
        scheme, _, rest = url.partition(":")
        if scheme in ("udp", "udpin", "udpout", "udpbcast", "tcp", "tcpin") and not self.config.allow_non_loopback:
            if not (rest.startswith("127.") or rest.startswith("localhost:")):
                raise ValueError(f"refusing to serve MAVLink on {url!r}: only 127.0.0.1 unless "
                                 "ServerConfig.allow_non_loopback is set")
        self.conn = mavutil.mavlink_connection(url, source_system=self.config.system_id,
                                               source_component=self.config.component_id, autoreconnect=True)
        self.conn.mav.robust_parsing = True
        if getattr(self.conn, "udp_server", False):
            self.conn.write = self._udp_write
            self.conn.recv = self._udp_recv
        if self.config.signing_key is not None:
            self.conn.setup_signing(self.config.signing_key, sign_outgoing=True, allow_unsigned_callback=None)
            self._signing_store.restore(self.conn.mav.signing)  # what was accepted before a restart stays old
            problem = self._signing_store.problem
            if problem is not None:
                self.state_problems.append(problem)
                self.warnings.append(f"{problem}; signing timestamps start from the clock")
        self._stop.clear()
        for target, name in ((self._rx_loop, "mavlink-rx"), (self._timer_loop, "mavlink-timer")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads.clear()
        self._save_signing(force=True)
        if self.conn is not None:
            try:
                self.conn.close()
            except Exception:  # noqa: BLE001
                pass
            self.conn = None
        self._unsub()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _udp_recv(self, n=None) -> bytes:
        """udpin: one datagram, remembering its source address (pymavlink's keeps no per-packet
        sender). Packets still buffered from the previous datagram are parsed first, so that each
        message is credited to the address it came from."""
        conn = self.conn
        if conn.mav.buf_len() > 0 and not self._buffered_first:
            self._buffered_first = True
            return b""
        self._buffered_first = False
        try:
            data, address = conn.port.recvfrom(65535)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return b""
        self._rx_address = address
        self.stats["datagrams"] = self.stats.get("datagrams", 0) + 1
        return data

    def _udp_write(self, buf: bytes) -> None:
        """udpin: send to the destinations :meth:`_send` chose, each one on its own (a dead peer's ICMP
        error must not stop the datagram to the others)."""
        port = self.conn.port
        for address in self._tx_addresses:
            for _ in range(2):  # a ConnectionRefusedError may be a pending error from an earlier send
                try:
                    port.sendto(buf, address)
                    break
                except ConnectionRefusedError:
                    continue
                except OSError:
                    break

    def _ground_addresses(self) -> list:
        """udpin: the addresses that sent a GCS HEARTBEAT within PEER_TIMEOUT_S (telemetry goes there)."""
        now = time.monotonic()
        stale = [a for a, t in self._gcs_addresses.items() if now - t > PEER_TIMEOUT_S]
        for a in stale:
            self._gcs_addresses.pop(a, None)
        return list(self._gcs_addresses)

    def _destinations(self, to) -> tuple:
        replying = threading.get_ident() == self._rx_ident
        if to == DEFAULT:
            to = self._rx_address if replying else GROUND
        if to != GROUND:
            return (to,) if to is not None else ()
        addresses = self._ground_addresses()
        if replying and self._rx_address is not None and self._rx_address not in addresses:
            addresses.append(self._rx_address)
        return tuple(addresses)

    def _allowed(self, buckets: dict, key, rate: float, burst: float) -> bool:
        """Rate limit per peer ``key``; the table of peers is bounded (the oldest entries go)."""
        bucket = buckets.get(key)
        if bucket is None:
            if len(buckets) >= 1024:
                for k in list(buckets)[:256]:
                    del buckets[k]
            bucket = buckets[key] = _Bucket(rate, burst)
        return bucket.take()

    @property
    def local_port(self) -> int | None:
        """The bound port (useful with a port of 0 in tests)."""
        c = self.conn
        if c is None:
            return None
        sock = getattr(c, "port", None) if not hasattr(c, "listen") else c.listen
        try:
            return sock.getsockname()[1]
        except Exception:  # noqa: BLE001
            return None

    # ---------------------------------------------------------------------- daemon-facing API
    def active_mission(self) -> ActiveMission:
        return self._active

    @property
    def mission_version(self) -> int:
        return self._active.version

    def waypoints(self) -> tuple[mm.Waypoint, ...]:
        return self._active.waypoints

    def fence(self) -> mm.Mission:
        return self._lists[1]

    def rally(self) -> mm.Mission:
        return self._lists[2]

    @property
    def current_seq(self) -> int:
        return self._current_seq

    def current_request(self) -> tuple[int, int]:
        """(counter, seq): the counter changes each time the GCS sets the current item."""
        return self._current_request, self._current_seq

    # The three calls below are made from the daemon's tick: they only queue the message (a deque
    # append, never a lock or a socket); the timer thread sends it within 10 ms.
    def set_current(self, seq: int) -> None:
        """Daemon: the vehicle now flies item ``seq``. MISSION_CURRENT goes out when it changes."""
        seq = int(seq)
        if seq == self._current_seq and self._current_announced:
            return
        self._current_seq = seq
        self._current_announced = True
        self._outbox.append(self._send_mission_current)

    def item_reached(self, seq: int) -> None:
        """Daemon: item ``seq`` reached. Sends MISSION_ITEM_REACHED."""
        self._reached = int(seq)
        self._outbox.append(lambda: self._send(lambda m: m.mission_item_reached_send(int(seq))))

    def latest_setpoint(self) -> Setpoint | None:
        return self._setpoint

    def setpoint_age(self) -> float | None:
        sp = self._setpoint
        return None if sp is None else time.monotonic() - sp.received_s

    def gcs_heartbeat_age(self) -> float | None:
        t = self._gcs_heartbeat
        return None if t is None else time.monotonic() - t

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Daemon: send a STATUSTEXT (at most 50 bytes are kept)."""
        self._outbox.append(lambda: self._status(text, severity))

    def _status(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO, to=DEFAULT) -> None:
        """A STATUSTEXT. Sent while handling a request it explains a refusal to the requester only, at
        most STATUS_RATE_PER_S per peer (the rest are dropped: a bad request must not cause a flood)."""
        if threading.get_ident() == self._rx_ident and to == DEFAULT:
            key = self._rx_address if self._rx_address is not None else "link"
            if not self._allowed(self._status_buckets, key, STATUS_RATE_PER_S, STATUS_BURST):
                return
        data = text.encode("utf-8", "replace")[:50]
        self._send(lambda m: m.statustext_send(severity, data), to)

    def limits(self) -> mm.MissionLimits:
        p = self.params
        return mm.MissionLimits(depth_max_m=p.get("LIM_DEPTH_MAX"), max_items=self.config.max_items,
                                speed_max_mps=p.get("GUI_SPD_MAX"), range_max_m=p.get("LIM_RANGE_MAX"),
                                acceptance_max_m=self.config.acceptance_max_m, origin=self.config.origin)

    # ------------------------------------------------------------------------------ internals
    def _time_boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def _send(self, fn, to=DEFAULT) -> None:
        """Encode and send one message. ``to``: DEFAULT (the requester while handling a request, the
        ground stations otherwise), GROUND, or one udpin address. On udpin every reply to one address
        is rate limited (REPLY_RATE_PER_S); other links have one peer and ``to`` does not matter."""
        conn = self.conn
        if conn is None:
            return
        udp = conn.write == self._udp_write
        addresses = self._destinations(to) if udp else ()
        if udp and to != GROUND and len(addresses) == 1 and threading.get_ident() == self._rx_ident:
            if not self._allowed(self._reply_buckets, addresses[0], REPLY_RATE_PER_S, REPLY_BURST):
                self.stats["limited"] = self.stats.get("limited", 0) + 1
                return
        with self._send_lock:
            self._tx_addresses = addresses
            try:
                fn(conn.mav)
                self.stats["tx"] += 1
            except (OSError, struct.error, ValueError, TypeError):
                pass

    def _make_active(self, mission: mm.Mission) -> ActiveMission:
        wps = mm.to_waypoints(mission, self.config.origin, self.params.get("GUI_CRUISE_SPD"),
                              self.params.get("GUI_ACC_RAD"))
        self._revision += 1
        return ActiveMission(self._version, self._revision, mission, wps)

    def _on_param_change(self, name: str, value: float) -> None:
        if name in ("GUI_CRUISE_SPD", "GUI_ACC_RAD"):
            with self._lock:
                self._active = self._make_active(self._lists[0])

    # persistence
    def _load_list(self, mission_type: int) -> mm.Mission:
        if self.state_dir is None:
            return mm.Mission((), mission_type)
        try:
            return storage.load_mission_list(self.state_dir, mission_type)
        except storage.CorruptStateFile as e:
            self.state_problems.append(e)
            self.warnings.append(f"{e}; starting with an empty {mm.MISSION_TYPE_NAMES[mission_type]}")
            return mm.Mission((), mission_type)
        except OSError as e:
            self.warnings.append(f"{storage.mission_path(self.state_dir, mission_type)}: unreadable ({e}); "
                                 "starting with an empty list")
            return mm.Mission((), mission_type)

    def _commit(self, mission: mm.Mission) -> None:
        """Persist then publish a whole, validated list (caller holds the lock)."""
        if self.state_dir is not None:
            storage.save_mission_list(self.state_dir, mission)
        self._lists[mission.mission_type] = mission
        if mission.mission_type == 0:
            self._version += 1
            self._active = self._make_active(mission)
            self._current_seq = 0
            self._reached = None

    # ------------------------------------------------------------------------------ threads
    def _rx_loop(self) -> None:
        conn = self.conn
        self._rx_ident = threading.get_ident()
        while not self._stop.is_set():
            try:
                msg = conn.recv_msg()
            except Exception:  # noqa: BLE001 - garbage must never kill the link
                self.stats["bad"] += 1
                continue
            if msg is None:
                self._wait_readable(conn)
                continue
            self.stats["rx"] += 1
            try:
                self._dispatch(msg)
            except Exception as e:  # noqa: BLE001
                self.stats["bad"] += 1
                self.warnings.append(f"handler error on {msg.get_type()}: {e!r}")
                del self.warnings[:-50]

    def _wait_readable(self, conn) -> None:
        try:
            r, _, _ = select.select([conn.fd], [], [], 0.1)
        except (OSError, ValueError):
            time.sleep(0.05)
            return
        port = getattr(conn, "port", None)
        if r and hasattr(conn, "listen") and port is not None:
            # tcpin: a readable socket that gives no data means the client went away
            try:
                if port.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b"":
                    port.close()
                    conn.port = None
                    conn.fd = conn.listen.fileno()
            except BlockingIOError:
                pass
            except OSError:
                conn.port = None
                conn.fd = conn.listen.fileno()

    def _timer_loop(self) -> None:
        period = MIN_INTERVAL_S
        nxt = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                while self._outbox:
                    self._outbox.popleft()()
                self._periodic(now)
                self._mission_timeouts(now)
                self._save_signing(now)
            except Exception as e:  # noqa: BLE001
                self.warnings.append(f"timer error: {e!r}")
                del self.warnings[:-50]
            nxt += period
            delay = nxt - time.monotonic()
            if delay < -0.5:
                nxt = time.monotonic()
                delay = 0
            self._stop.wait(max(0.0, delay))

    def _save_signing(self, now: float | None = None, force: bool = False) -> None:
        """Persist the signing timestamps (every signing.SAVE_PERIOD_S when they changed; at stop)."""
        conn = self.conn
        if conn is None or self.config.signing_key is None:
            return
        try:
            self._signing_store.save_if_due(conn.mav.signing, now, force)
        except OSError as e:
            self.warnings.append(f"signing timestamps not stored: {e}")
            del self.warnings[:-50]

    def _periodic(self, now: float) -> None:
        tel = None
        for msgid, interval in list(self._intervals.items()):
            if interval <= 0:
                continue
            due = self._next_due.get(msgid, 0.0)
            if now < due:
                continue
            self._next_due[msgid] = max(due + interval, now) if due > 0 else now + interval
            if msgid == mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
                age = self.setpoint_age()
                if age is None or age > self.params.get("FS_SP_TMO"):
                    continue
            if tel is None:
                tel = self.vehicle.telemetry()
            self._send_message(msgid, tel)

    # ------------------------------------------------------------------------------ telemetry
    def _send_message(self, msgid: int, tel: TelemetrySnapshot | None = None) -> bool:
        if tel is None:
            tel = self.vehicle.telemetry()
        M = mavlink
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._send_heartbeat(tel)
        elif msgid == M.MAVLINK_MSG_ID_SYS_STATUS:
            self._send_sys_status(tel)
        elif msgid == M.MAVLINK_MSG_ID_ATTITUDE:
            s = tel.state
            if s is None:
                return True
            self._send(lambda m: m.attitude_send(self._time_boot_ms(), 0.0, s[3], _wrap(s[4]), 0.0, s[8], s[9]))
        elif msgid == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            s = tel.state
            if s is None:
                return True
            vn, ve, vd = _ned_velocity(s)
            self._send(lambda m: m.local_position_ned_send(self._time_boot_ms(), s[0], s[1], s[2], vn, ve, vd))
        elif msgid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            s = tel.state
            if s is None:
                return True
            o = self.config.origin
            lat, lon = o.to_latlon(s[0], s[1])
            vn, ve, vd = _ned_velocity(s)
            hdg = int(round(math.degrees(s[4]) * 100)) % 36000
            self._send(lambda m: m.global_position_int_send(
                self._time_boot_ms(), int(round(lat * 1e7)), int(round(lon * 1e7)),
                int(round((o.alt_m - s[2]) * 1000)), int(round(-s[2] * 1000)),
                _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), hdg))
        elif msgid == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            self._send_mission_current(tel)
        elif msgid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            landed = M.MAV_LANDED_STATE_IN_AIR if tel.armed else M.MAV_LANDED_STATE_ON_GROUND
            self._send(lambda m: m.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, landed))
        elif msgid == M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            sp = self._setpoint
            if sp is None:
                return True
            z = lambda v: 0.0 if v is None else v  # noqa: E731
            self._send(lambda m: m.position_target_local_ned_send(
                self._time_boot_ms(), M.MAV_FRAME_LOCAL_NED, sp.type_mask, z(sp.north_m), z(sp.east_m),
                z(sp.depth_m), z(sp.vn_mps), z(sp.ve_mps), z(sp.vd_mps), 0.0, 0.0, 0.0, z(sp.yaw_rad),
                z(sp.yaw_rate_rad_s)))
        elif msgid == M.MAVLINK_MSG_ID_HOME_POSITION:
            o = self.config.origin
            self._send(lambda m: m.home_position_send(int(round(o.lat_deg * 1e7)), int(round(o.lon_deg * 1e7)),
                                                      int(round(o.alt_m * 1000)), 0.0, 0.0, 0.0,
                                                      [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0))
        elif msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._send_autopilot_version()
        else:
            return False
        return True

    def _send_heartbeat(self, tel: TelemetrySnapshot) -> None:
        M = mavlink
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if tel.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if tel.mode in (VehicleMode.MISSION, VehicleMode.HOLD, VehicleMode.RETURN, VehicleMode.SURFACE):
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        if tel.mode == VehicleMode.OFFBOARD:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if tel.mode != VehicleMode.IDLE:
            base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if tel.failsafe:
            status = M.MAV_STATE_CRITICAL
        elif tel.armed:
            status = M.MAV_STATE_ACTIVE
        else:
            status = M.MAV_STATE_STANDBY
        self._send(lambda m: m.heartbeat_send(M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_GENERIC, base,
                                              tel.mode.custom_mode, status))

    def _send_sys_status(self, tel: TelemetrySnapshot) -> None:
        M = mavlink
        present = (M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_AHRS)
        enabled = present if tel.armed else M.MAV_SYS_STATUS_AHRS
        health = present if tel.nav_valid else (present & ~M.MAV_SYS_STATUS_AHRS)
        load = int(max(0.0, min(1.0, tel.loop.load)) * 1000)
        volt = 0xFFFF if tel.battery_voltage_v is None else int(tel.battery_voltage_v * 1000)
        rem = -1 if tel.battery_remaining_pct is None else int(tel.battery_remaining_pct)
        self._send(lambda m: m.sys_status_send(present, enabled, health, load, volt, -1, rem, 0, 0,
                                               tel.loop.overruns & 0xFFFF, 0, 0, 0))

    def _send_mission_current(self, tel: TelemetrySnapshot | None = None) -> None:
        if tel is None:
            tel = self.vehicle.telemetry()
        n = len(self._lists[0])
        if n == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif self.vehicle.mission_running():
            state = mavlink.MISSION_STATE_ACTIVE
        elif self._reached is not None and self._reached >= n - 1:
            state = mavlink.MISSION_STATE_COMPLETE
        elif self._reached is not None and tel.mode != VehicleMode.MISSION:
            state = mavlink.MISSION_STATE_PAUSED
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        mode = 1 if tel.mode == VehicleMode.MISSION else 2
        seq = self._current_seq
        self._send(lambda m: m.mission_current_send(seq, n, state, mode), GROUND)  # state: for everyone

    def _send_autopilot_version(self) -> None:
        parts = [int(p) for p in (__version__.split(".") + ["0", "0"])[:3]]
        sw = (parts[0] << 24) | (parts[1] << 16) | (parts[2] << 8) | 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
        uid = (0x4155560000000000 | self.config.system_id)  # "AUV" + system id
        self._send(lambda m: m.autopilot_version_send(CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                      0, 0, uid, [0] * 18))

    # ------------------------------------------------------------------------------ dispatch
    def _for_me(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.config.system_id) and tc in (0, self.config.component_id)

    def _dispatch(self, msg) -> None:
        t = msg.get_type()
        if t == "BAD_DATA":
            self.stats["bad"] += 1
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src[0] == self.config.system_id and src[1] == self.config.component_id:
            return  # our own echo
        h = self._handlers.get(t)
        if h is None:
            return
        if t != "HEARTBEAT" and hasattr(msg, "target_system") and not self._for_me(msg):
            return
        h(self, msg, src)

    def _on_heartbeat(self, msg, src) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            now = time.monotonic()
            self._gcs_heartbeat = now
            last = self._gcs_peers.get(src)
            self._gcs_peers[src] = now
            if self._rx_address is not None:
                if self._rx_address not in self._gcs_addresses:
                    last = None  # a new address of a known ground station: greet it too
                self._gcs_addresses[self._rx_address] = now
            if (last is None or now - last > 3.0) and self.config.heartbeat_on_new_peer:
                self._send_heartbeat(self.vehicle.telemetry())
            if last is None or now - last > 3.0:
                for problem in self.state_problems:
                    self._status(problem.short(), mavlink.MAV_SEVERITY_CRITICAL)

    # -- mission upload ------------------------------------------------------------------------
    def _ack(self, src, result: int, mission_type: int, to=DEFAULT) -> None:
        self._send(lambda m: m.mission_ack_send(src[0], src[1], result, mission_type), to)

    def _request(self, up: _Upload, seq: int, both: bool = False) -> None:
        p, to = up.partner, (up.address if up.address is not None else DEFAULT)
        if up.legacy or both:
            self._send(lambda m: m.mission_request_send(p[0], p[1], seq, up.mission_type), to)
        if not up.legacy or both:
            self._send(lambda m: m.mission_request_int_send(p[0], p[1], seq, up.mission_type), to)
        up.last_activity = time.monotonic()

    def _on_mission_count(self, msg, src) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt not in mm.MISSION_TYPES:
            return self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        with self._lock:
            up = self._upload
            now = time.monotonic()
            if up is not None and up.partner != src and now - up.last_activity < self.config.mission_timeout_s:
                if not (self._is_ground_station(src) and not self._is_ground_station(up.partner)):
                    return self._ack(src, mavlink.MAV_MISSION_DENIED, mt)
                # a ground station takes the slot from a partner that never said it is one
                self._ack(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type, self._to(up))
                self._upload = None
            if mt == 0 and self.vehicle.mission_running():
                self._upload = None
                self._status("mission upload denied: mission running", mavlink.MAV_SEVERITY_WARNING)
                return self._ack(src, mavlink.MAV_MISSION_DENIED, mt)
            if msg.count > self.config.max_items:
                self._upload = None
                return self._ack(src, mavlink.MAV_MISSION_NO_SPACE, mt)
            if msg.count == 0:
                self._upload = None
                self._commit(mm.Mission((), mt))
                self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mt)
                if mt == 0:
                    self._send_mission_current()
                return
            self._upload = up = _Upload(src, mt, msg.count, last_activity=now, address=self._rx_address)
            self._completed = None
            self._request(up, 0)

    def _on_mission_item(self, msg, src) -> None:
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        mt = getattr(msg, "mission_type", 0)
        with self._lock:
            up = self._upload
            if up is None or up.partner != src:
                c = self._completed
                if c is not None and c[0] == src and c[1] == mt and msg.seq == c[2] - 1:
                    self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mt)  # our ACK was lost: say it again
                return
            if mt != up.mission_type:
                self._upload = None
                return self._ack(src, mavlink.MAV_MISSION_INVALID, mt)
            if not is_int and not up.items:
                up.legacy = True
            expected = len(up.items)
            if msg.seq >= up.count:
                self._upload = None
                return self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)
            if msg.seq != expected:
                # duplicate (our request crossed a retry) or out of order: ask for the one we need
                up.retries = 0
                return self._request(up, expected)
            params = (msg.param1, msg.param2, msg.param3, msg.param4)
            if is_int:
                item = mm.MissionItem.from_int(msg.command, msg.frame, params, msg.x, msg.y, msg.z,
                                               bool(msg.autocontinue), mt)
            else:
                item = mm.MissionItem(msg.command, msg.frame, *[float(p) for p in params], float(msg.x),
                                      float(msg.y), float(msg.z), bool(msg.autocontinue), mt)
            try:
                mm.validate_item(item, self.limits(), msg.seq)
            except mm.ValidationError as e:
                self._upload = None
                self._status(_item_refusal_text(msg.seq, item, is_int, e), mavlink.MAV_SEVERITY_WARNING)
                return self._ack(src, e.result, mt)
            up.items.append(item)
            up.retries = 0
            if len(up.items) < up.count:
                return self._request(up, len(up.items))
            # whole list received
            self._upload = None
            mission = mm.Mission(tuple(up.items), mt)
            if mt == 0 and self.vehicle.mission_running():
                return self._ack(src, mavlink.MAV_MISSION_DENIED, mt)
            try:
                mm.validate_mission(mission, self.limits())
                self._commit(mission)
            except mm.ValidationError as e:
                return self._ack(src, e.result, mt)
            except OSError as e:
                self._status(f"mission not stored: {e.strerror}"[:50], mavlink.MAV_SEVERITY_ERROR)
                return self._ack(src, mavlink.MAV_MISSION_ERROR, mt)
            self._completed = (src, mt, up.count, time.monotonic())
            self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mt)
        if mt == 0:
            self._send_mission_current()

    def _is_ground_station(self, src: tuple[int, int]) -> bool:
        """``src`` sent a GCS HEARTBEAT within PEER_TIMEOUT_S."""
        t = self._gcs_peers.get(src)
        return t is not None and time.monotonic() - t <= PEER_TIMEOUT_S

    @staticmethod
    def _to(up: _Upload):
        return up.address if up.address is not None else DEFAULT

    def _mission_timeouts(self, now: float) -> None:
        with self._lock:
            up = self._upload
            if up is None or now - up.last_activity < self.config.mission_timeout_s:
                return
            if up.retries >= self.config.mission_retries:
                self._upload = None
                self._ack(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type, self._to(up))
                self._status("mission upload timed out; previous kept", mavlink.MAV_SEVERITY_WARNING, self._to(up))
                return
            up.retries += 1
            self._request(up, len(up.items), both=not up.items)

    # -- mission download, clear, set current --------------------------------------------------
    def _on_request_list(self, msg, src) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt not in mm.MISSION_TYPES:
            return self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        with self._lock:
            snap = self._lists[mt]
            self._downloads[src] = snap
        self._send(lambda m: m.mission_count_send(src[0], src[1], len(snap), mt))

    def _on_request_item(self, msg, src) -> None:
        mt = getattr(msg, "mission_type", 0)
        if mt not in mm.MISSION_TYPES:
            return self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        with self._lock:
            snap = self._downloads.get(src)
            if snap is None or snap.mission_type != mt:
                snap = self._lists[mt]
        if not 0 <= msg.seq < len(snap):
            return self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)
        it = snap.items[msg.seq]
        cur = 1 if (mt == 0 and msg.seq == self._current_seq) else 0
        if msg.get_type() == "MISSION_REQUEST_INT":
            self._send(lambda m: m.mission_item_int_send(
                src[0], src[1], msg.seq, it.frame, it.command, cur, int(it.autocontinue), it.param1, it.param2,
                it.param3, it.param4, it.x_int(), it.y_int(), it.z, mt))
        else:
            self._send(lambda m: m.mission_item_send(
                src[0], src[1], msg.seq, it.frame, it.command, cur, int(it.autocontinue), it.param1, it.param2,
                it.param3, it.param4, it.x, it.y, it.z, mt))

    def _on_mission_ack(self, msg, src) -> None:
        with self._lock:
            self._downloads.pop(src, None)
            up = self._upload
            if up is not None and up.partner == src and msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self._upload = None  # the GCS cancelled its upload

    def _on_clear_all(self, msg, src) -> None:
        mt = getattr(msg, "mission_type", 0)
        types = mm.MISSION_TYPES if mt == mm.MISSION_TYPE_ALL else (mt,)
        if mt != mm.MISSION_TYPE_ALL and mt not in mm.MISSION_TYPES:
            return self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mt)
        with self._lock:
            if 0 in types and self.vehicle.mission_running():
                return self._ack(src, mavlink.MAV_MISSION_DENIED, mt)
            try:
                for t in types:
                    self._commit(mm.Mission((), t))
            except OSError:
                return self._ack(src, mavlink.MAV_MISSION_ERROR, mt)
        self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mt)
        self._send_mission_current()

    def _gcs_set_current(self, seq: int) -> bool:
        with self._lock:
            if not 0 <= seq < len(self._lists[0]):
                return False
            self._current_seq = seq
            self._current_request += 1
            self._reached = None
        self._send_mission_current()
        return True

    def _on_set_current(self, msg, src) -> None:
        if not self._gcs_set_current(int(msg.seq)):
            self._status(f"set current {msg.seq}: no such item", mavlink.MAV_SEVERITY_WARNING)
            self._send_mission_current()

    def _on_partial(self, msg, src) -> None:
        # partial list transfers are optional in the protocol; a whole list is always used here
        self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, getattr(msg, "mission_type", 0))

    # -- parameters ----------------------------------------------------------------------------
    def _send_param(self, name: str, to=DEFAULT) -> None:
        v = self.params.get(name)
        idx = self.params.index(name)
        n = len(self.params)
        self._send(lambda m: m.param_value_send(name.encode(), v, mavlink.MAV_PARAM_TYPE_REAL32, n, idx), to)

    def _on_param_request_list(self, msg, src) -> None:
        for name in list(self.params):
            self._send_param(name)

    def _on_param_request_read(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            defs = self.params.definitions()
            if msg.param_index >= len(defs):
                return
            name = defs[msg.param_index].name
        if name in self.params:
            self._send_param(name)

    def _on_param_set(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        if name not in self.params:
            self._status(f"no parameter {name}"[:50], mavlink.MAV_SEVERITY_WARNING)
            return
        try:
            self.params.set(name, float(msg.param_value))
        except ParamError as e:
            self._status(str(e)[:50], mavlink.MAV_SEVERITY_WARNING)
        except OSError as e:
            self._status(f"{name} not stored: {e.strerror}"[:50], mavlink.MAV_SEVERITY_ERROR)
        else:
            return self._send_param(name, GROUND)  # a new value: every ground station updates its cache
        self._send_param(name)  # refused: the value in force, to the requester only

    # -- commands ------------------------------------------------------------------------------
    def _on_command_long(self, msg, src) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(msg.command, p, src)

    def _on_command_int(self, msg, src) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(msg.command, p, src)

    def _command(self, cmd: int, p: tuple, src) -> None:
        M = mavlink
        result = M.MAV_RESULT_UNSUPPORTED
        after = None
        try:
            if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
                if p[0] not in (0.0, 1.0):
                    result = M.MAV_RESULT_DENIED
                else:
                    result = self.vehicle.request_arm(p[0] == 1.0, force=(p[1] == 21196.0))
            elif cmd == M.MAV_CMD_DO_SET_MODE:
                mode = decode_mode(p[0], p[1], p[2])
                result = M.MAV_RESULT_UNSUPPORTED if mode is None else self._start_or_mode(mode)
            elif cmd == M.MAV_CMD_MISSION_START:
                first = int(p[0]) if math.isfinite(p[0]) and p[0] >= 0 else self._current_seq
                result = self._mission_start(first)
            elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                result = self.vehicle.request_mode(VehicleMode.RETURN)
            elif cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
                seq = int(p[0]) if math.isfinite(p[0]) else -1
                result = M.MAV_RESULT_ACCEPTED if self._gcs_set_current(seq) else M.MAV_RESULT_DENIED
            elif cmd in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                         M.MAV_CMD_GET_HOME_POSITION):
                if cmd == M.MAV_CMD_REQUEST_MESSAGE:
                    msgid = int(p[0]) if math.isfinite(p[0]) else -1
                elif cmd == M.MAV_CMD_GET_HOME_POSITION:
                    msgid = M.MAVLINK_MSG_ID_HOME_POSITION
                else:
                    msgid = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                if msgid in self._intervals:
                    result = M.MAV_RESULT_ACCEPTED
                    after = msgid
                else:
                    result = M.MAV_RESULT_UNSUPPORTED
            elif cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
                result = self._set_interval(int(p[0]) if math.isfinite(p[0]) else -1, p[1])
            elif cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
                msgid = int(p[0]) if math.isfinite(p[0]) else -1
                if msgid in self._intervals:
                    iv = self._intervals[msgid]
                    us = int(iv * 1e6) if iv > 0 else -1
                    after = lambda: self._send(lambda m: m.message_interval_send(msgid, us))  # noqa: E731
                    result = M.MAV_RESULT_ACCEPTED
        except Exception:  # noqa: BLE001 - a vehicle error is a failed command, not a dead link
            result = MAV_RESULT_FAILED
        self._send(lambda m: m.command_ack_send(cmd, int(result), 0, 0, src[0], src[1]))
        if callable(after):
            after()
        elif after is not None:
            self._send_message(after)

    def _start_or_mode(self, mode: VehicleMode) -> int:
        if mode == VehicleMode.IDLE:
            # a mode change never changes the arming state: IDLE is what a disarmed vehicle already is,
            # and an armed one is stopped by COMPONENT_ARM_DISARM, not by a mode request
            return MAV_RESULT_DENIED if self.vehicle.telemetry().armed else MAV_RESULT_ACCEPTED
        if mode == VehicleMode.MISSION:
            return self._mission_start(self._current_seq)
        return self.vehicle.request_mode(mode)

    def _mission_start(self, first: int) -> int:
        n = len(self._lists[0])
        builtin = getattr(self.vehicle, "has_builtin_reference", False)  # a trial reference, no list
        if not builtin and (n == 0 or not 0 <= first < n):
            return MAV_RESULT_DENIED
        result = self.vehicle.request_mission_start(first)
        if result == MAV_RESULT_ACCEPTED:
            self._current_seq = first
            self._send_mission_current()
        return result

    def _set_interval(self, msgid: int, interval_us: float) -> int:
        if msgid not in self._intervals or not math.isfinite(interval_us):
            return MAV_RESULT_UNSUPPORTED
        if interval_us == -1:
            iv = 0.0
        elif interval_us == 0:
            iv = self.config.intervals.get(msgid, DEFAULT_INTERVALS.get(msgid, 0.0))
        elif interval_us > 0:
            iv = min(MAX_INTERVAL_S, max(MIN_INTERVAL_S, interval_us * 1e-6))
        else:
            return MAV_RESULT_DENIED
        if msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and interval_us != 0 and not (
                HEARTBEAT_INTERVAL_MIN_S <= interval_us * 1e-6 <= HEARTBEAT_INTERVAL_MAX_S):
            return MAV_RESULT_DENIED  # the heartbeat is not optional, nor a flood
        self._intervals[msgid] = iv
        self._next_due[msgid] = 0.0
        return MAV_RESULT_ACCEPTED

    # -- setpoints -----------------------------------------------------------------------------
    def _on_set_position_target(self, msg, src) -> None:
        tm = msg.type_mask
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return self._reject_setpoint(f"setpoint frame {msg.coordinate_frame} unsupported")

        def f(bit, v):
            return None if tm & bit else float(v)

        vals = (f(TM_X, msg.x), f(TM_Y, msg.y), f(TM_Z, msg.z), f(TM_VX, msg.vx), f(TM_VY, msg.vy),
                f(TM_VZ, msg.vz), f(TM_YAW, msg.yaw), f(TM_YAW_RATE, msg.yaw_rate))
        if any(v is not None and not math.isfinite(v) for v in vals):
            return self._reject_setpoint("setpoint with a non-finite value")
        if all(v is None for v in vals):
            return self._reject_setpoint("setpoint ignores every field")
        n, e, d, vn, ve, vd, yaw, yr = vals
        if d is not None:
            if d > self.params.get("LIM_DEPTH_MAX"):
                return self._reject_setpoint(f"setpoint depth {d:g} m below the limit")
            d = max(0.0, d)
        vmax = self.params.get("GUI_SPD_MAX")
        if math.sqrt(sum((v or 0.0) ** 2 for v in (vn, ve, vd))) > vmax + 1e-6:
            return self._reject_setpoint(f"setpoint speed above {vmax:g} m/s")
        self._setpoint = Setpoint(n, e, d, vn, ve, vd, yaw, yr, tm, msg.time_boot_ms, time.monotonic(), src)

    def _reject_setpoint(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_statustext_reject > 1.0:
            self._last_statustext_reject = now
            self._status(text[:50], mavlink.MAV_SEVERITY_WARNING)

    # -- FTP -----------------------------------------------------------------------------------
    def _on_ftp(self, msg, src) -> None:
        if msg.target_system not in (0, self.config.system_id):
            return
        pl = bytes(msg.payload)
        if len(pl) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", pl, 0)
        err = FTP_ERR_FILE_NOT_FOUND if opcode in (3, 4, 6, 7, 9, 10, 11, 13, 14, 15) else FTP_ERR_UNKNOWN_COMMAND
        reply = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0)
        reply += bytes([err])
        reply = list(reply + bytes(251 - len(reply)))
        self._send(lambda m: m.file_transfer_protocol_send(0, src[0], src[1], reply))

    _handlers = {
        "HEARTBEAT": _on_heartbeat,
        "MISSION_COUNT": _on_mission_count,
        "MISSION_ITEM_INT": _on_mission_item,
        "MISSION_ITEM": _on_mission_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request_item,
        "MISSION_REQUEST": _on_request_item,
        "MISSION_ACK": _on_mission_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
        "MISSION_WRITE_PARTIAL_LIST": _on_partial,
        "MISSION_REQUEST_PARTIAL_LIST": _on_partial,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target,
        "FILE_TRANSFER_PROTOCOL": _on_ftp,
    }


# ArduSub's custom-mode numbers, which MAVProxy sends (param2, sub mode 0) to any MAV_TYPE_SUBMARINE,
# for the modes we fly. Its others (STABILIZE 0, ACRO 1, ALT_HOLD 2, CIRCLE 7, MANUAL 19, ...) we do not
# have: they are refused. Where a number is also a PX4 main mode (3 POSCTL, 4 AUTO without a sub mode),
# the ArduSub meaning wins: MAVSDK, the PX4-speaking client, always sends AUTO with its sub mode.
ARDUSUB_MODES: dict[int, VehicleMode] = {
    3: VehicleMode.MISSION,    # AUTO
    4: VehicleMode.OFFBOARD,   # GUIDED
    9: VehicleMode.SURFACE,    # SURFACE
    16: VehicleMode.HOLD,      # POSHOLD
}


def decode_mode(base_mode: float, custom_mode: float, custom_sub_mode: float) -> VehicleMode | None:
    """DO_SET_MODE parameters -> a mode, or None for a mode we do not have (refused).

    With MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in ``base_mode``: our HEARTBEAT encoding (PX4's main << 16 |
    sub << 24) in param2; PX4's (main, sub) in param2/param3 as MAVSDK sends it; or, with sub mode 0,
    an ArduSub mode number as MAVProxy sends it (:data:`ARDUSUB_MODES`; PX4's OFFBOARD 6 is taken as
    well). Without it, the standard flags choose: AUTO -> MISSION, GUIDED -> OFFBOARD, none -> IDLE."""
    if not all(math.isfinite(v) for v in (base_mode, custom_mode, custom_sub_mode)):
        return None
    if not (0 <= base_mode <= 0xFF and 0 <= custom_mode <= 0xFFFFFFFF and 0 <= custom_sub_mode <= 0xFF):
        return None
    base, cm, sub = int(base_mode), int(custom_mode), int(custom_sub_mode)
    if base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        if cm > 0xFF:
            return VehicleMode.from_px4((cm >> 16) & 0xFF, (cm >> 24) & 0xFF) if cm & 0xFFFF == 0 else None
        if sub != 0:
            return VehicleMode.from_px4(cm, sub)
        if cm == VehicleMode.OFFBOARD.main_mode:
            return VehicleMode.OFFBOARD
        return ARDUSUB_MODES.get(cm)
    if base & mavlink.MAV_MODE_FLAG_AUTO_ENABLED:
        return VehicleMode.MISSION
    if base & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED:
        return VehicleMode.OFFBOARD
    if base & ~mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 0:
        return VehicleMode.IDLE
    return None


def _item_refusal_text(seq: int, item: mm.MissionItem, is_int: bool, error: mm.ValidationError) -> str:
    """The STATUSTEXT (at most 50 bytes) that explains a refused item. A LOCAL_NED MISSION_ITEM_INT
    whose x/y lies out of range is most likely MAVProxy's: it scales x/y by 1e7 (as lat/lon) in every
    frame where the spec says 1e4, so each metre arrives as a kilometre; nothing in the packet tells
    the two apart, so the text says what to do instead."""
    if is_int and item.frame == mm.MAV_FRAME_LOCAL_NED and error.result in (mm.INVALID_PARAM5_X,
                                                                            mm.INVALID_PARAM6_Y):
        return f"item {seq} local {math.hypot(item.x, item.y):.0f} m out: use a global frame"[:50]
    return f"item {seq}: {error.args[0]}"[:50]


def _param_name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\x00", 1)[0].strip()


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _i16(v: float) -> int:
    return int(max(-32768, min(32767, round(v))))


def _ned_velocity(s) -> tuple[float, float, float]:
    th, psi, u, v, w = s[3], s[4], s[5], s[6], s[7]
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    vn = cp * ct * u - sp * v + cp * st * w
    ve = sp * ct * u + cp * v + sp * st * w
    vd = -st * u + ct * w
    return vn, ve, vd
