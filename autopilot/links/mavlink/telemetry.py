"""Telemetry streams (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`): the periodic
messages at their intervals, and each message built from a :class:`TelemetrySnapshot`.
"""

from __future__ import annotations

import math
import time

from autopilot import __version__
from autopilot.links.mavlink import esc
from autopilot.links.mavlink.peers import GROUND
from autopilot.links.mavlink.vehicle import TelemetrySnapshot, VehicleMode
from mission.mavlink2 import mavlink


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
    esc.MSG_ID_ESC_STATUS: 0.2,  # only with DroneCAN ESC feedback (QGroundControl's ESC page)
    esc.MSG_ID_ESC_INFO: 1.0,
}
MIN_INTERVAL_S = 0.01   # the timer thread runs at 100 Hz
MAX_INTERVAL_S = 10.0   # a stream asked to be slower is sent at this rate: an interval cannot hide a stream
# The heartbeat may only be set within these bounds [s]: ground stations declare the link lost after a
# few missed 1 Hz heartbeats, and faster than 5 Hz is a flood, not a heartbeat.
HEARTBEAT_INTERVAL_MIN_S, HEARTBEAT_INTERVAL_MAX_S = 0.2, 1.0

CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)


class TelemetryStreams:
    """HEARTBEAT, SYS_STATUS, ATTITUDE, positions, MISSION_CURRENT, ... at their intervals."""

    # ------------------------------------------------------------------------------ internals
    def _time_boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def _periodic(self, now: float) -> None:
        """Each stream when due: at the link's interval to the ground stations that set none of their
        own, and at its own interval to each one that did (udpin: SET_MESSAGE_INTERVAL changes only
        the requester's streams, so one peer cannot flood the others)."""
        own = self._peer_intervals
        ground = self._ground_addresses() if own else ()
        tel = [None]
        for msgid, interval in list(self._intervals.items()):
            others = frozenset(a for a in ground if msgid not in own.get(a, {})) if own else None
            self._stream_if_due(now, msgid, interval, self._next_due, msgid, others, tel)
        for address in ground:
            for msgid, interval in list(own.get(address, {}).items()):
                self._stream_if_due(now, msgid, interval, self._peer_due, (address, msgid), frozenset((address,)),
                                    tel)

    def _stream_if_due(self, now: float, msgid: int, interval: float, dues: dict, key, to, tel: list) -> None:
        """Send stream ``msgid`` to ``to`` (None: the ground stations) when ``dues[key]`` has come."""
        if interval <= 0 or (to is not None and not to):
            return
        due = dues.get(key, 0.0)
        if now < due:
            return
        dues[key] = max(due + interval, now) if due > 0 else now + interval
        if msgid == mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            age = self.setpoint_age()
            if age is None or age > self.params.get("FS_SP_TMO"):
                return
        if tel[0] is None:
            tel[0] = self.vehicle.telemetry()
        self._stream.to = to
        try:
            self._send_message(msgid, tel[0])
        finally:
            self._stream.to = None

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
        elif msgid in (esc.MSG_ID_ESC_STATUS, esc.MSG_ID_ESC_INFO):
            build = esc.esc_status_messages if msgid == esc.MSG_ID_ESC_STATUS else esc.esc_info_messages
            for msg in build(tel.escs, int(time.time() * 1e6)):
                self._send(lambda m, msg=msg: m.send(msg))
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
        # MAVLink 2 extensions: total, mission_state (MISSION_STATE_*), mission_mode (1: in the mission
        # mode, 2: suspended). The progress (persisted: it survives a restart) says complete or paused.
        n = len(self._lists[0])
        prog = getattr(self, "_progress", None)
        if prog is not None and prog.fingerprint != self._active.plan.fingerprint:
            prog = None
        running = self.vehicle.mission_running()  # ahead of the snapshot's mode by up to a tick
        if n == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif running:
            state = mavlink.MISSION_STATE_ACTIVE
        elif prog is not None and prog.state == "complete":
            state = mavlink.MISSION_STATE_COMPLETE
        elif prog is not None:
            state = mavlink.MISSION_STATE_PAUSED
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        mode = 1 if running or tel.mode == VehicleMode.MISSION else 2
        seq = prog.seq if prog is not None and n > 0 else self._current_seq
        to = getattr(self._stream, "to", None) or GROUND  # state: for every ground station
        self._send(lambda m: m.mission_current_send(seq, n, state, mode), to)

    def _send_autopilot_version(self) -> None:
        parts = [int(p) for p in (__version__.split(".") + ["0", "0"])[:3]]
        sw = (parts[0] << 24) | (parts[1] << 16) | (parts[2] << 8) | 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
        uid = (0x4155560000000000 | self.config.system_id)  # "AUV" + system id
        self._send(lambda m: m.autopilot_version_send(CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                      0, 0, uid, [0] * 18))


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
