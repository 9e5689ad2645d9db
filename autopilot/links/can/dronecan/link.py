""":class:`DroneCanVehicleLink`: the vehicle link with the actuators on DroneCAN (``can.actuator_protocol: dronecan``).

The navigation state keeps arriving on the project's DBC frames (11-bit identifiers), on the same bus,
and the DBC status group still goes out; the DBC command group does not. Instead, per control tick:

* ``uavcan.equipment.esc.RawCommand`` every tick (zeros when disabled: disarmed or a failsafe that
  zeroes the actuators), sent only from the tick, so a stopped loop stops the commands and the ESCs'
  own timeout stops the motors;
* ``uavcan.equipment.actuator.ArrayCommand`` (UNITLESS) every ``rate_hz / fin_rate_hz`` ticks;
* with the status group (``loop.telemetry_rate_hz``): ArmingStatus and SafetyState at 2 Hz, NodeStatus
  at 1 Hz; GetNodeInfo requests are answered as they come.

Extended (29-bit) frames go to the DroneCAN node, standard ones to the nav receiver: neither sees the
other's traffic, and DroneCAN frames are never counted as nav rejections. On ``close``: three zero
RawCommands, ArmingStatus 0, SafetyState 0 (ON), NodeStatus OFFLINE.
"""

from __future__ import annotations

import logging
from typing import Any, Mapping, Sequence

import can

from ..bus import open_bus
from ..link import CanVehicleLink
from ..protocol import codec
from .node import AutopilotNode
from .profile import DroneCanProfile

#: python-can filter passing every extended frame (DroneCAN) beside the nav group's filter
EXTENDED_FILTER = {"can_id": 0, "can_mask": 0, "extended": True}
SHUTDOWN_ZERO_COMMANDS = 3

log = logging.getLogger("autopilot")


class _Dispatch:
    """Routes received frames: extended ones to the DroneCAN node, the rest to the nav receiver."""

    def __init__(self, link: "DroneCanVehicleLink", nav_rx) -> None:
        self.link, self.nav_rx = link, nav_rx

    def feed(self, fid, data, is_extended=False, is_error=False, **kw):
        if is_extended and not is_error and not kw.get("is_remote") and not kw.get("is_fd"):
            self.link._dronecan_frame(fid, bytes(data))
            return None
        return self.nav_rx.feed(fid, data, is_extended=is_extended, is_error=is_error, **kw)


class DroneCanVehicleLink(CanVehicleLink):
    """``DroneCanVehicleLink(bus_config, profile, rate_hz, telemetry_rate_hz)``; see the module docstring."""

    def __init__(self, bus_config: Mapping[str, Any] | None = None, *, profile: DroneCanProfile, rate_hz: float,
                 telemetry_rate_hz: float = 10.0, bus: can.BusABC | None = None, software_version=(0, 0),
                 **kwargs) -> None:
        if bus is None:
            if bus_config is None:
                raise ValueError("DroneCanVehicleLink needs a bus_config or a bus")
            bus = open_bus(bus_config, can_filters=[codec("nav").can_filter(), EXTENDED_FILTER])
        super().__init__(bus=bus, **kwargs)
        self.node = AutopilotNode(profile, rate_hz, software_version=software_version)
        self._nav_rx = _Dispatch(self, self._nav_rx)
        self._fin_every = max(1, int(round(rate_hz / profile.fin_rate_hz)))
        self._status_calls = 0
        self._telemetry_rate_hz = telemetry_rate_hz
        self._pending: list[tuple[int, bytes]] = []  #: answers to send after the poll
        self._ticks_sent = 0
        self._conflict_reported = False

    # --- receive -------------------------------------------------------------------------------------
    def _dronecan_frame(self, fid: int, data: bytes) -> None:
        self._pending += self.node.feed(fid, data)

    def poll(self, now_s: float, timeout_s: float = 0.0) -> int:
        taken = super().poll(now_s, timeout_s)
        if self.node.id_conflicts and not self._conflict_reported:
            self._conflict_reported = True
            log.error("another DroneCAN node sends with node ID %d (can.dronecan.node_id): give one of them "
                      "another ID", self.node.node_id)
        if self._pending:
            frames, self._pending = self._pending, []
            self._send_extended(frames)
        return taken

    # --- transmit ------------------------------------------------------------------------------------
    def _send_extended(self, frames: Sequence[tuple[int, bytes]]) -> bool:
        try:
            batch = getattr(self.bus, "send_frames", None)
            if batch is not None:
                batch(frames, extended=True, timeout=0.05)
            else:
                for fid, data in frames:
                    self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=True), timeout=0.05)
        except (can.CanError, OSError):
            self._stats.tx_errors += 1
            return False
        if self.logger is not None:
            self.logger.log_tx_frames(frames, extended=True)
        return True

    def send_commands(self, tick: int, thrusts: Sequence[float], fins: Sequence[float] = (), *,
                      enable: bool = True, saturated: bool = False, failsafe: bool = False) -> bool:
        """One control tick: RawCommand, and ArrayCommand when its period has come. ``tick`` (the nav
        tick) is not carried: DroneCAN commands have no echo."""
        node = self.node
        frames = node.raw_command_frames(thrusts, enable)
        if node.profile.servos and self._ticks_sent % self._fin_every == 0:
            frames += node.array_command_frames(fins, enable)
        self._ticks_sent += 1
        node.tick()
        return self._send_extended(frames)

    def send_status(self, *, mode: str | int, armed: bool, faults: int = 0, **kwargs) -> bool:
        ok = super().send_status(mode=mode, armed=armed, faults=faults, **kwargs)
        node = self.node
        node.set_state(faults, operational=self.latest_nav() is not None)
        frames: list[tuple[int, bytes]] = []
        every_half_s = max(1, int(round(self._telemetry_rate_hz / 2.0)))
        if self._status_calls % every_half_s == 0:
            frames += node.safety_frames(armed)
        if self._status_calls % (2 * every_half_s) == 0:
            frames += node.node_status_frames()
        self._status_calls += 1
        return (self._send_extended(frames) if frames else True) and ok

    # --- feedback ------------------------------------------------------------------------------------
    def actuator_fault(self, now_s: float) -> str | None:
        """An ESC silent beyond its timeout or reporting errors (the failsafe's cause), or None. ``now_s``:
        the daemon's time (the tick's), which the feedback received since is stamped with."""
        self.node.clock(now_s)
        return self.node.actuator_fault()

    def actuator_telemetry(self):
        """:class:`~autopilot.links.can.dronecan.node.ActuatorTelemetry`: ESC and servo feedback."""
        return self.node.actuator_telemetry()

    def close(self) -> None:
        if self._closed:
            return
        node = self.node
        frames = []
        for _ in range(SHUTDOWN_ZERO_COMMANDS):
            frames += node.raw_command_frames((), enable=False)
        frames += node.safety_frames(False, outputs_enabled=False)
        node.set_state(0, operational=True, offline=True)
        frames += node.node_status_frames()
        self._send_extended(frames)
        super().close()
