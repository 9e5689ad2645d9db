"""Who may command the vehicle (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`).

Telemetry goes to ground stations only (:mod:`.peers`); so do state changes. A message that changes
the vehicle's state (arming, mode, mission start, return, the current item, reboot; a mission upload
or clear; a parameter set; a setpoint) is accepted only from a peer that is a ground station:

* its (system, component) sent a HEARTBEAT of a ground station (``MAV_TYPE_GCS``, or autopilot
  ``MAV_AUTOPILOT_INVALID``) within ``FS_GCS_TMO`` seconds, and on a udpin link so did the address
  the message came from;
* when ``mavlink.gcs_sysids`` is set, its system ID is in that list (a heartbeat from another system
  does not make it a ground station at all: no telemetry, no ground-link clock).

Anyone else gets the denial the protocol has (COMMAND_ACK DENIED, MISSION_ACK DENIED, PARAM_VALUE of
the value in force, nothing for a setpoint) and one STATUSTEXT per ``DENIAL_PERIOD_S`` per peer
saying why. Reading (lists, parameters, message requests) stays open: it changes nothing. Without
signing a heartbeat is easily forged, so this keeps out the careless, not an attacker: the daemon
says so at start and to each ground station that connects (signing is what keeps an attacker out).
"""

from __future__ import annotations

import time

from mission.mavlink2 import mavlink

DENIAL_PERIOD_S = 5.0  #: at most one denial STATUSTEXT per peer this often [s]
SIGNING_OFF_WARNING = "signing off: any station on the link can command"

#: messages that change the vehicle's state; the commands among COMMAND_LONG / COMMAND_INT that do
STATE_MESSAGES = ("MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
                  "PARAM_SET", "SET_POSITION_TARGET_LOCAL_NED")
STATE_COMMANDS = {mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "arming", mavlink.MAV_CMD_DO_SET_MODE: "mode",
                  mavlink.MAV_CMD_MISSION_START: "mission start", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "return",
                  mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: "current item",
                  mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: "reboot"}


class AccessControl:
    """Ground stations command; other peers read (see module docstring)."""

    def _listed(self, sysid: int) -> bool:
        """``sysid`` may be a ground station (``mavlink.gcs_sysids``, or any when that is empty)."""
        allowed = self.config.gcs_sysids
        return not allowed or sysid in allowed

    def _command_refusal(self, src: tuple[int, int]) -> str | None:
        """Why ``src`` (on the datagram's address) may not change the vehicle's state, or None."""
        if not self._listed(src[0]):
            return f"sysid {src[0]} not in gcs_sysids"
        tmo = self.params.get("FS_GCS_TMO")
        now = time.monotonic()
        heard = self._gcs_peers.get(src)
        if heard is None or now - heard > tmo:
            return f"{src[0]}/{src[1]} sent no GCS heartbeat"
        if self._udpin and self._rx_address is not None:
            heard = self._gcs_addresses.get(self._rx_address)
            if heard is None or now - heard > tmo:
                return "no GCS heartbeat from this address"
        return None

    def _may_command(self, src: tuple[int, int], what: str) -> bool:
        """True when ``src`` may; otherwise counts the denial and explains it (rate limited)."""
        why = self._command_refusal(src)
        if why is None:
            return True
        self.stats["denied"] = self.stats.get("denied", 0) + 1
        key = self._rx_address if self._rx_address is not None else src
        now = time.monotonic()
        if now - self._denial_told.get(key, -DENIAL_PERIOD_S) >= DENIAL_PERIOD_S:
            if len(self._denial_told) >= 1024:
                self._denial_told.clear()
            self._denial_told[key] = now
            self._status(f"denied {what}: {why}"[:50], mavlink.MAV_SEVERITY_WARNING)
        return False

    def _deny_message(self, msg, src) -> None:
        """The protocol's answer to a state-changing message from a peer that may not send it."""
        t = msg.get_type()
        if t.startswith("MISSION_"):
            self._ack(src, mavlink.MAV_MISSION_DENIED, getattr(msg, "mission_type", 0))
        elif t == "PARAM_SET":
            from autopilot.links.mavlink.parameter_protocol import _param_name

            name = _param_name(msg.param_id)
            if name in self.params:
                self._send_param(name)  # the value in force, to the requester only
