"""MAVLink 2 vehicle side: the server (life cycle, threads, dispatch), one module per microservice.

The protocol handling lives in mixins, one module each: :mod:`.mission_protocol` (mission, fence,
rally transfers; the accepted lists, their persistence and progress in :mod:`.mission_lists`),
:mod:`.parameter_protocol`, :mod:`.commands` (arming, modes, message requests and intervals),
:mod:`.setpoints` (offboard), :mod:`.telemetry` (streams), :mod:`.signing` (keys, persisted
timestamps), :mod:`.ftp`; :mod:`.peers` decides who gets what on a udpin link.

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
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autopilot.links.mavlink import signing, storage
from autopilot.links.mavlink.access import AccessControl
from autopilot.links.mavlink.commands import ARDUSUB_MODES, CommandProtocol, decode_mode  # noqa: F401
from autopilot.links.mavlink.ftp import FtpProtocol
from autopilot.links.mavlink.mission_lists import ActiveMission  # noqa: F401 - part of this module's API
from autopilot.links.mavlink.mission_protocol import MissionProtocol, _Upload
from autopilot.links.mavlink.parameter_protocol import ParameterProtocol
from autopilot.links.mavlink.peers import (DAEMON_TEXT_BURST, DAEMON_TEXT_RATE_PER_S, DEFAULT, GROUND,  # noqa: F401
                                          PEER_TIMEOUT_S, REPLY_BURST, REPLY_RATE_PER_S, STATUS_BURST,
                                          STATUS_RATE_PER_S, PeerRouting, _Bucket)
from autopilot.links.mavlink.setpoints import (TM_VX, TM_VY, TM_VZ, TM_X, TM_Y, TM_YAW,  # noqa: F401
                                               TM_YAW_RATE, TM_Z, Setpoint, SetpointProtocol)
from autopilot.links.mavlink.signing import load_signing_key  # noqa: F401 - part of this module's API
from autopilot.links.mavlink.storage import STORE_FILES
from autopilot.links.mavlink.telemetry import (CAPABILITIES, DEFAULT_INTERVALS, MIN_INTERVAL_S,  # noqa: F401
                                               TelemetryStreams)
from autopilot.links.mavlink.vehicle import VehicleInterface
from autopilot.parameters import ParameterStore
from mission import model as mm
from mission.mavlink2 import mavlink, mavutil

# The names this module has always offered (the daemon, the tools and the tests import them from here).
__all__ = ["ActiveMission", "ARDUSUB_MODES", "CAPABILITIES", "DEFAULT_INTERVALS", "MIN_INTERVAL_S", "PEER_TIMEOUT_S",
           "STORE_FILES", "MavlinkServer", "ServerConfig", "Setpoint", "decode_mode", "load_signing_key",
           "TM_X", "TM_Y", "TM_Z", "TM_VX", "TM_VY", "TM_VZ", "TM_YAW", "TM_YAW_RATE"]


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
    gcs_sysids: tuple[int, ...] = ()  # the system IDs that may be ground stations (empty: any; access.py)


def _config_from_mapping(cls, d: dict) -> "ServerConfig":
    """ServerConfig from a config mapping (e.g. the daemon's YAML ``mavlink:`` section).

    Keys: connect, state_dir, system_id, component_id, origin {lat, lon, alt}, max_items,
    mission_timeout_s, mission_retries, signing_key_file. Unknown keys are refused."""
    known = {"connect", "state_dir", "system_id", "component_id", "origin", "max_items", "mission_timeout_s",
             "mission_retries", "signing_key_file", "acceptance_max_m", "allow_non_loopback", "gcs_sysids"}
    unknown = set(d) - known
    if unknown:
        raise ValueError(f"mavlink config: unknown keys {sorted(unknown)}")
    kw = {k: d[k] for k in known - {"origin", "signing_key_file", "gcs_sysids"} if k in d}
    if d.get("gcs_sysids"):
        kw["gcs_sysids"] = tuple(int(v) for v in d["gcs_sysids"])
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


class MavlinkServer(PeerRouting, AccessControl, MissionProtocol, ParameterProtocol, CommandProtocol, SetpointProtocol,
                    TelemetryStreams, FtpProtocol):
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
        self._buffered_first = 0   # bytes the parser held after its last pass over a datagram
        self._udpin = False
        self._reply_buckets: dict[Any, _Bucket] = {}
        self._status_buckets: dict[Any, _Bucket] = {}
        self._intervals = dict(config.intervals)
        self._next_due: dict[int, float] = {}
        self._peer_intervals: dict[Any, dict[int, float]] = {}  # udpin: address -> its own stream intervals
        self._peer_due: dict[tuple, float] = {}                  # (address, msgid) -> when next due
        self._stream = threading.local()  # .to: where the stream this thread sends goes (a frozenset)
        self._last_statustext_reject = 0.0
        self._denial_told: dict = {}  # peer -> when it was last told why it was denied (access.py)
        self._held: dict = {}          # peer -> (message, until, address): waiting for its first heartbeat
        self._releasing = False        # a held message is being handled again (it is not held twice)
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
        self._udpin = bool(getattr(self.conn, "udp_server", False))  # many peers on one socket
        if self._udpin:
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

    def gcs_heartbeat_age(self) -> float | None:
        t = self._gcs_heartbeat
        return None if t is None else time.monotonic() - t

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Daemon: send a STATUSTEXT (at most 50 bytes are kept); notices and below at most
        DAEMON_TEXT_RATE_PER_S (a DO_JUMP loop over a reached point reports a jump every tick)."""
        if severity >= mavlink.MAV_SEVERITY_NOTICE and not self._allowed(
                self._status_buckets, "daemon", DAEMON_TEXT_RATE_PER_S, DAEMON_TEXT_BURST):
            self.stats["texts_dropped"] = self.stats.get("texts_dropped", 0) + 1
            return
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

    def _send(self, fn, to=DEFAULT) -> None:
        """Encode and send one message. ``to``: DEFAULT (the requester while handling a request, the
        ground stations otherwise), GROUND, or one udpin address. On udpin every reply to one address
        is rate limited (REPLY_RATE_PER_S); other links have one peer and ``to`` does not matter."""
        conn = self.conn
        if conn is None:
            return
        udp = self._udpin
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
                if self._held:
                    self._release_held()  # grace over: denied
                self._wait_readable(conn)
                continue
            self.stats["rx"] += 1
            if self.config.signing_key is not None and self._signing_store.has_new_stream(conn.mav.signing):
                self._save_signing(force=True)  # a new signed stream: on disk before it changes anything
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
        what = self._state_change(msg)
        if what is not None and not self._may_command(msg, src, what):
            return  # only ground stations change the state (access.py)
        h(self, msg, src)

    #: message type -> handler (each in its microservice's module)
    _handlers = {**PeerRouting.PEER_HANDLERS, **MissionProtocol.MISSION_HANDLERS,
                 **ParameterProtocol.PARAMETER_HANDLERS, **CommandProtocol.COMMAND_HANDLERS,
                 **SetpointProtocol.SETPOINT_HANDLERS, **FtpProtocol.FTP_HANDLERS}
