"""Commands (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`): COMMAND_LONG and
COMMAND_INT, arming, modes (:func:`decode_mode`), mission start, message requests and intervals.
"""

from __future__ import annotations

import math

from autopilot.links.mavlink.telemetry import (DEFAULT_INTERVALS, HEARTBEAT_INTERVAL_MAX_S,
                                                HEARTBEAT_INTERVAL_MIN_S, MAX_INTERVAL_S, MIN_INTERVAL_S)
from autopilot.links.mavlink.vehicle import (MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED,
                                             MAV_RESULT_UNSUPPORTED, VehicleMode)
from mission.mavlink2 import mavlink


MAX_PEERS_WITH_OWN_INTERVALS = 64  # udpin: peers with their own stream intervals (the oldest goes)


class CommandProtocol:
    """The commands the vehicle accepts; any other is answered MAV_RESULT_UNSUPPORTED."""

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
                # param1 >= 0: start at that item, jump counters afresh; -1 (or NaN): resume
                result = self._mission_start(int(p[0])) if math.isfinite(p[0]) and p[0] >= 0 else self._resume()
            elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                result = self.vehicle.request_mode(VehicleMode.RETURN)
            elif cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
                seq = int(p[0]) if math.isfinite(p[0]) else -1
                ok = self._gcs_set_current(seq, reset=p[1] == 1.0)  # param2 1: reset the jump counters
                result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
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
                    iv = self._peer_intervals.get(self._rx_address, self._intervals).get(msgid, self._intervals[msgid])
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
            return self._resume()
        return self.vehicle.request_mode(mode)

    def _resume(self) -> int:
        """Start from the persisted item with the persisted jump counters (mission_protocol: resume)."""
        seq, jumps = self.resume_point()
        return self._mission_start(seq, jumps)

    def _mission_start(self, first: int, jumps: tuple = ()) -> int:
        n = len(self._lists[0])
        builtin = getattr(self.vehicle, "has_builtin_reference", False)  # a trial reference, no list
        if not builtin and (n == 0 or not 0 <= first < n):
            return MAV_RESULT_DENIED
        self._set_start(first, jumps)
        result = self.vehicle.request_mission_start(first)
        if result == MAV_RESULT_ACCEPTED:
            self._current_seq = first
            self._note_progress(first, jumps)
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
        if self._udpin and self._rx_address is not None:  # many peers: only the requester's streams
            own = self._peer_intervals.get(self._rx_address)
            if own is None:
                if len(self._peer_intervals) >= MAX_PEERS_WITH_OWN_INTERVALS:
                    self._peer_intervals.pop(next(iter(self._peer_intervals)))
                own = self._peer_intervals[self._rx_address] = {}
            own[msgid] = iv
            self._peer_due[(self._rx_address, msgid)] = 0.0
            return MAV_RESULT_ACCEPTED
        self._intervals[msgid] = iv
        self._next_due[msgid] = 0.0
        return MAV_RESULT_ACCEPTED

    #: message type -> handler, merged into MavlinkServer._handlers
    COMMAND_HANDLERS = {
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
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
