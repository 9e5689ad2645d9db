"""The mission protocol (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`): upload with
one partner at a time, download, clear, set current, for the mission, fence and rally lists. What an
accepted list becomes, and its persistence and progress, is :mod:`.mission_lists`.

MISSION_WRITE_PARTIAL_LIST stays refused (UNSUPPORTED, with a STATUSTEXT): a partial update of a
mission being flown would change items under the executor and the jump counters; the whole list is
uploaded instead (it is small: 1000 items at most).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from autopilot.links.mavlink.mission_lists import MissionLists
from autopilot.links.mavlink.peers import DEFAULT
from mission import fence as geofence
from mission import model as mm
from mission.mavlink2 import mavlink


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



class MissionProtocol(MissionLists):
    """The transfers of the mission, fence and rally lists (the lists themselves: :class:`MissionLists`)."""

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
                refused, warning = geofence.upload_check(mission, self._lists, self.limits())
                if refused is not None:  # leaves the fence: named in a STATUSTEXT, previous list kept
                    self._status(refused.short, mavlink.MAV_SEVERITY_WARNING)
                    return self._ack(src, refused.result, mt)
                self._commit(mission)
                if warning is not None:
                    self._status(warning, mavlink.MAV_SEVERITY_WARNING)
            except mm.ValidationError as e:
                self._status(str(e)[:50], mavlink.MAV_SEVERITY_WARNING)
                return self._ack(src, e.result, mt)
            except OSError as e:
                self._status(f"mission not stored: {e.strerror}"[:50], mavlink.MAV_SEVERITY_ERROR)
                return self._ack(src, mavlink.MAV_MISSION_ERROR, mt)
            self._completed = (src, mt, up.count, time.monotonic())
            self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mt)
        if mt == 0:
            self._send_mission_current()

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

    def _gcs_set_current(self, seq: int, reset: bool = False) -> bool:
        """The ground moves the current item (``reset``: the jump counters start over). A running mission
        flies on from it; otherwise the next resume starts there."""
        with self._lock:
            if not 0 <= seq < len(self._lists[0]):
                return False
            self._current_seq = seq
            self._current_request += 1
            self._reached = None
            jumps = () if reset else self.resume_point()[1]
            self._set_start(seq, jumps)
            self._note_progress(seq, jumps)
        if self.vehicle.mission_running():
            self.vehicle.request_mission_start(seq)
        self._send_mission_current()
        return True

    def _on_set_current(self, msg, src) -> None:
        if not self._gcs_set_current(int(msg.seq)):
            self._status(f"set current {msg.seq}: no such item", mavlink.MAV_SEVERITY_WARNING)
            self._send_mission_current()

    def _on_partial(self, msg, src) -> None:
        # partial list transfers are optional in the protocol; a whole list is always used here (module
        # docstring: why), and the ground station is told so
        self._status("partial mission update unsupported: send all", mavlink.MAV_SEVERITY_WARNING)
        self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, getattr(msg, "mission_type", 0))

    #: message type -> handler, merged into MavlinkServer._handlers
    MISSION_HANDLERS = {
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
    }


def _item_refusal_text(seq: int, item: mm.MissionItem, is_int: bool, error: mm.ValidationError) -> str:
    """The STATUSTEXT (at most 50 bytes) that explains a refused item. A LOCAL_NED MISSION_ITEM_INT
    whose x/y lies out of range is most likely MAVProxy's: it scales x/y by 1e7 (as lat/lon) in every
    frame where the spec says 1e4, so each metre arrives as a kilometre; nothing in the packet tells
    the two apart, so the text says what to do instead."""
    if is_int and item.frame == mm.MAV_FRAME_LOCAL_NED and error.result in (mm.INVALID_PARAM5_X,
                                                                            mm.INVALID_PARAM6_Y):
        return f"item {seq} local {math.hypot(item.x, item.y):.0f} m out: use a global frame"[:50]
    return f"item {seq}: {error.args[0]}"[:50]
