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

from autopilot.links.mavlink.peers import SIGNING_OFF_WARNING  # noqa: F401 - what the greeting says
from mission.mavlink2 import mavlink

DENIAL_PERIOD_S = 5.0  #: at most one denial STATUSTEXT per peer this often [s]
#: A state change from a peer never heard at all waits this long for its first GCS heartbeat before it
#: is denied [s]: MAVProxy runs ``--cmd`` as soon as it hears the vehicle, a second before it sends its
#: own first heartbeat. One message per peer waits (the latest), for at most MAX_HELD peers.
HEARTBEAT_GRACE_S, MAX_HELD = 1.5, 64

#: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN by number: the vehicle does not support it (UNSUPPORTED to a ground
#: station), and the generated reference lists the commands named in this package as supported
REBOOT_SHUTDOWN = 246

#: messages that change the vehicle's state; the commands among COMMAND_LONG / COMMAND_INT that do
STATE_MESSAGES = ("MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
                  "PARAM_SET", "SET_POSITION_TARGET_LOCAL_NED")
STATE_COMMANDS = {mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "arming", mavlink.MAV_CMD_DO_SET_MODE: "mode",
                  mavlink.MAV_CMD_MISSION_START: "mission start", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "return",
                  mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: "current item",
                  REBOOT_SHUTDOWN: "reboot"}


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

    def _state_change(self, msg) -> str | None:
        """What ``msg`` would change (for the denial), or None when it only reads."""
        t = msg.get_type()
        if t in STATE_MESSAGES:
            return t.lower()
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            return STATE_COMMANDS.get(msg.command)
        return None

    def _may_command(self, msg, src: tuple[int, int], what: str) -> bool:
        """True when ``src`` may; otherwise the message waits for a first heartbeat (HEARTBEAT_GRACE_S)
        or is denied: the protocol's denial and a STATUSTEXT saying why (rate limited)."""
        why = self._command_refusal(src)
        if why is None:
            return True
        if src not in self._gcs_peers and self._listed(src[0]) and not self._releasing:
            if src in self._held or len(self._held) < MAX_HELD:
                previous = self._held.get(src)
                self._held[src] = (msg, time.monotonic() + HEARTBEAT_GRACE_S, self._rx_address)
                if previous is not None:  # one waits per peer: the one before it is denied now
                    self._deny(previous[0], src, self._state_change(previous[0]), why)
                return False
        self._deny(msg, src, what, why)
        return False

    def _release_held(self, src=None) -> None:
        """Receive thread: the held message of ``src`` (its heartbeat came: handled now), and every
        held message whose grace is over (denied now, to the address it came from)."""
        now = time.monotonic()
        for key in [k for k, (_m, until, _a) in list(self._held.items()) if k == src or until <= now]:
            msg, _until, address = self._held.pop(key)
            here, self._rx_address, self._releasing = self._rx_address, address, True
            try:
                self._dispatch(msg)
            finally:
                self._rx_address, self._releasing = here, False

    def _deny(self, msg, src, what: str, why: str) -> None:
        self.stats["denied"] = self.stats.get("denied", 0) + 1
        key = self._rx_address if self._rx_address is not None else src
        now = time.monotonic()
        if now - self._denial_told.get(key, -DENIAL_PERIOD_S) >= DENIAL_PERIOD_S:
            if len(self._denial_told) >= 1024:
                self._denial_told.clear()
            self._denial_told[key] = now
            self._status(f"denied {what}: {why}"[:50], mavlink.MAV_SEVERITY_WARNING)
        self._deny_message(msg, src)

    def _deny_message(self, msg, src) -> None:
        """The protocol's answer to a state-changing message from a peer that may not send it."""
        t = msg.get_type()
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            self._send(lambda m: m.command_ack_send(msg.command, mavlink.MAV_RESULT_DENIED, 0, 0, src[0], src[1]))
        elif t.startswith("MISSION_"):
            self._ack(src, mavlink.MAV_MISSION_DENIED, getattr(msg, "mission_type", 0))
        elif t == "PARAM_SET":
            from autopilot.links.mavlink.parameter_protocol import _param_name

            name = _param_name(msg.param_id)
            if name in self.params:
                self._send_param(name)  # the value in force, to the requester only
