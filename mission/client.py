"""MAVLink mission protocol client (ground side): upload, download, clear, set current, start.

Speaks MISSION_ITEM_INT (MAVLink 2), with the protocol's timeouts and retries: a request that gets no
answer within ``timeout_s`` is sent again, up to ``retries`` times, then :class:`MissionError` is
raised with a one-line reason (the vehicle's MAV_MISSION_RESULT name when it refused).

    with MissionClient("udpout:127.0.0.1:14550") as c:
        c.upload(mission, progress=lambda done, total: ...)
        back = c.download()
"""

from __future__ import annotations

import math
import time
from typing import Callable


from mission import model as mm
from mission.mavlink2 import mavlink, mavutil


Progress = Callable[[int, int], None]

RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                5: "IN_PROGRESS", 6: "CANCELLED"}


class MissionError(RuntimeError):
    """A failed operation; ``result`` is the vehicle's MAV_MISSION_RESULT / MAV_RESULT when it answered."""

    def __init__(self, message: str, result: int | None = None):
        super().__init__(message)
        self.result = result


class MissionClient:
    def __init__(self, url: str, target_system: int = 1, target_component: int = 1,
                 source_system: int = 245, source_component: int = 190, timeout_s: float = 1.5,
                 retries: int = 5, signing_key: bytes | None = None, connect_timeout_s: float = 5.0):
        self.url = url
        self.ts, self.tc = target_system, target_component
        self.timeout_s, self.retries = timeout_s, retries
        self.conn = mavutil.mavlink_connection(url, source_system=source_system,
                                               source_component=source_component)
        self.conn.mav.robust_parsing = True
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
        self.connect_timeout_s = connect_timeout_s
        self.vehicle_heartbeat = None
        self._last_status: tuple[float, str] | None = None
        self._last_heartbeat = -math.inf

    def _reason(self) -> str:
        """The vehicle's last STATUSTEXT if it came within the last second (it explains a refusal)."""
        ls = self._last_status
        if ls is not None and time.monotonic() - ls[0] < 1.0:
            return f" ({ls[1]})"
        return ""

    # -- plumbing --------------------------------------------------------------------------------
    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> "MissionClient":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                     mavlink.MAV_STATE_ACTIVE)
        self._last_heartbeat = time.monotonic()

    def _keepalive(self) -> None:
        """A heartbeat when the last is over a second old: the vehicle takes state changes only from a
        ground station it heard within FS_GCS_TMO (autopilot/links/mavlink/access.py)."""
        if time.monotonic() - self._last_heartbeat > 1.0:
            self.heartbeat()

    def connect(self) -> None:
        """Send our heartbeat until the vehicle answers."""
        deadline = time.monotonic() + self.connect_timeout_s
        while time.monotonic() < deadline:
            self.heartbeat()
            # any message from the vehicle will do (telemetry flows at 5-10 Hz once it has heard us)
            m = self._recv(["HEARTBEAT", "ATTITUDE", "SYS_STATUS", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                            "MISSION_CURRENT"], 0.5, lambda m: m.get_srcComponent() == self.tc)
            if m is not None:
                self.vehicle_heartbeat = m if m.get_type() == "HEARTBEAT" else None
                return
        raise MissionError(f"no heartbeat from system {self.ts} on {self.url} within {self.connect_timeout_s:g} s")

    def _recv(self, types, timeout: float, cond=None):
        """Next message of one of ``types`` from the target, or None after ``timeout`` seconds."""
        end = time.monotonic() + timeout
        conn = self.conn
        while True:
            m = conn.recv_msg()
            if m is None:
                left = end - time.monotonic()
                if left <= 0:
                    return None
                conn.select(min(left, 0.05))
                continue
            if m.get_srcSystem() != self.ts:
                continue
            if m.get_type() == "STATUSTEXT":
                self._last_status = (time.monotonic(), m.text)
            if m.get_type() not in types:
                continue
            if cond is not None and not cond(m):
                continue
            return m

    def _drain_status(self) -> None:
        self._recv(["STATUSTEXT"], 0.0)

    def _to_me(self, m) -> bool:
        return getattr(m, "target_system", 0) in (0, self.conn.mav.srcSystem)

    # -- mission protocol ------------------------------------------------------------------------
    def upload(self, mission: mm.Mission, progress: Progress | None = None) -> None:
        self._keepalive()
        mt = mission.mission_type
        items = mission.items
        n = len(items)
        mav = self.conn.mav
        if n == 0:
            return self.clear(mt)

        def send_count():
            mav.mission_count_send(self.ts, self.tc, n, mt)

        def send_item(seq):
            it = items[seq]
            mav.mission_item_int_send(self.ts, self.tc, seq, it.frame, it.command, 1 if seq == 0 else 0,
                                      int(it.autocontinue), it.param1, it.param2, it.param3, it.param4,
                                      it.x_int(), it.y_int(), it.z, mt)

        send_count()
        last_sent = None  # None: the count
        tries = 0
        done = 0
        while True:
            m = self._recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], self.timeout_s,
                           lambda m: self._to_me(m) and getattr(m, "mission_type", 0) == mt)
            if m is None:
                tries += 1
                if tries > self.retries:
                    where = "count" if last_sent is None else f"item {last_sent}"
                    raise MissionError(f"upload timed out: no answer after {where} ({self.retries} retries)")
                if last_sent is None:
                    send_count()
                else:
                    send_item(last_sent)
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_ACCEPTED:
                    if done >= n - 1 and last_sent == n - 1:
                        if progress:
                            progress(n, n)
                        return
                    continue  # a stale ACK from an earlier transaction
                where = f" at item {last_sent}" if last_sent is not None else ""
                time.sleep(0.02)  # the explaining STATUSTEXT may trail the ACK
                self._drain_status()
                raise MissionError(f"vehicle refused the mission{where}: {mm.RESULT_NAMES.get(m.type, m.type)}"
                                   f"{self._reason()}", m.type)
            seq = m.seq
            if not 0 <= seq < n:
                raise MissionError(f"vehicle requested item {seq} of {n}")
            tries = 0
            if m.get_type() == "MISSION_REQUEST":
                it = items[seq]
                mav.mission_item_send(self.ts, self.tc, seq, it.frame, it.command, 1 if seq == 0 else 0,
                                      int(it.autocontinue), it.param1, it.param2, it.param3, it.param4,
                                      it.x, it.y, it.z, mt)
            else:
                send_item(seq)
            last_sent = seq
            done = max(done, seq)
            if progress:
                progress(seq, n)

    def download(self, mission_type: int = mm.MISSION_TYPE_MISSION, progress: Progress | None = None) -> mm.Mission:
        mav = self.conn.mav
        n = None
        for _ in range(self.retries + 1):
            mav.mission_request_list_send(self.ts, self.tc, mission_type)
            m = self._recv(["MISSION_COUNT", "MISSION_ACK"], self.timeout_s,
                           lambda m: self._to_me(m) and getattr(m, "mission_type", 0) == mission_type)
            if m is None:
                continue
            if m.get_type() == "MISSION_ACK":
                raise MissionError(f"vehicle refused the download: {mm.RESULT_NAMES.get(m.type, m.type)}", m.type)
            n = m.count
            break
        if n is None:
            raise MissionError(f"download timed out: no MISSION_COUNT ({self.retries} retries)")
        items: list[mm.MissionItem] = []
        for seq in range(n):
            for _ in range(self.retries + 1):
                mav.mission_request_int_send(self.ts, self.tc, seq, mission_type)
                m = self._recv(["MISSION_ITEM_INT", "MISSION_ACK"], self.timeout_s,
                               lambda m: self._to_me(m) and (m.get_type() == "MISSION_ACK" or m.seq == seq))
                if m is None:
                    continue
                if m.get_type() == "MISSION_ACK":
                    if m.type == mavlink.MAV_MISSION_ACCEPTED:
                        continue
                    raise MissionError(f"vehicle refused item {seq}: {mm.RESULT_NAMES.get(m.type, m.type)}", m.type)
                items.append(mm.MissionItem.from_int(m.command, m.frame, (m.param1, m.param2, m.param3, m.param4),
                                                     m.x, m.y, m.z, bool(m.autocontinue), mission_type))
                break
            else:
                raise MissionError(f"download timed out at item {seq} ({self.retries} retries)")
            if progress:
                progress(seq + 1, n)
        mav.mission_ack_send(self.ts, self.tc, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return mm.Mission(tuple(items), mission_type)

    def clear(self, mission_type: int = mm.MISSION_TYPE_MISSION) -> None:
        self._keepalive()
        for _ in range(self.retries + 1):
            self.conn.mav.mission_clear_all_send(self.ts, self.tc, mission_type)
            m = self._recv(["MISSION_ACK"], self.timeout_s,
                           lambda m: self._to_me(m) and getattr(m, "mission_type", 0) == mission_type)
            if m is None:
                continue
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                raise MissionError(f"vehicle refused to clear: {mm.RESULT_NAMES.get(m.type, m.type)}", m.type)
            return
        raise MissionError(f"clear timed out ({self.retries} retries)")

    def set_current(self, seq: int, reset: bool = False) -> None:
        """DO_SET_MISSION_CURRENT; ``reset`` starts the vehicle's DO_JUMP counters over."""
        self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, seq, 1.0 if reset else 0.0)

    # -- commands --------------------------------------------------------------------------------
    def command(self, command: int, *params: float, check: bool = True) -> int:
        """COMMAND_LONG with retries; returns the MAV_RESULT (raises unless ACCEPTED when ``check``)."""
        self._keepalive()
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(self.retries + 1):
            self.conn.mav.command_long_send(self.ts, self.tc, command, attempt, *p)
            m = self._recv(["COMMAND_ACK"], self.timeout_s, lambda m: m.command == command and self._to_me(m))
            if m is None:
                continue
            if check and m.result != mavlink.MAV_RESULT_ACCEPTED:
                name = mavlink.enums["MAV_CMD"][command].name if command in mavlink.enums["MAV_CMD"] else command
                raise MissionError(f"{name} refused: {RESULT_NAMES.get(m.result, m.result)}", m.result)
            return m.result
        raise MissionError(f"command {command} timed out ({self.retries} retries)")

    def arm(self, arm: bool = True) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def start(self, first: int = 0, last: int = -1) -> None:
        """MISSION_START at item ``first`` (the vehicle's DO_JUMP counters start over)."""
        self.command(mavlink.MAV_CMD_MISSION_START, first, last)

    def resume(self, timeout_s: float = 3.0) -> int | None:
        """MISSION_START with param1 -1: the vehicle flies on from its persisted item and jump counters.
        Returns the item it resumed at (from MISSION_CURRENT), None if none came within ``timeout_s``."""
        self.command(mavlink.MAV_CMD_MISSION_START, -1, -1)
        m = self._recv(["MISSION_CURRENT"], timeout_s)
        return m.seq if m is not None else None

    def set_param(self, name: str, value: float) -> float:
        """PARAM_SET; returns the value the vehicle reports. Raises if it kept another value."""
        self._keepalive()
        for _ in range(self.retries + 1):
            self.conn.mav.param_set_send(self.ts, self.tc, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
            m = self._recv(["PARAM_VALUE"], self.timeout_s, lambda m: _pname(m.param_id) == name)
            if m is None:
                continue
            if not math.isclose(m.param_value, value, rel_tol=1e-6, abs_tol=1e-9):
                self._drain_status()
                raise MissionError(f"vehicle refused {name}={value:g}, kept {m.param_value:g}{self._reason()}")
            return m.param_value
        raise MissionError(f"param set {name} timed out")

    def get_param(self, name: str) -> float:
        for _ in range(self.retries + 1):
            self.conn.mav.param_request_read_send(self.ts, self.tc, name.encode(), -1)
            m = self._recv(["PARAM_VALUE"], self.timeout_s, lambda m: _pname(m.param_id) == name)
            if m is not None:
                return m.param_value
        raise MissionError(f"param read {name} timed out")


def _pname(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\x00", 1)[0]
