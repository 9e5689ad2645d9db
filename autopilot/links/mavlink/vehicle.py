"""The contract between the MAVLink server and the vehicle (the daemon), and a standalone vehicle.

The server (:class:`autopilot.links.mavlink.server.MavlinkServer`) runs in its own threads. It asks
the vehicle for a telemetry snapshot (at the telemetry rates) and forwards the ground's requests
(arm, mode, mission start). Every :class:`VehicleInterface` method is called from a MAVLink thread:
an implementation must be thread-safe and quick (record the request, answer, return; never wait for
a control tick).

What the daemon reads from the server is on the server itself (active mission, latest setpoint and
its age, parameters, GCS heartbeat age; see the server's docstring).
"""

from __future__ import annotations

import abc
import enum
import math
import threading
import time
from dataclasses import dataclass, field

# MAV_RESULT values (common dialect)
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_RESULT_IN_PROGRESS = 5


class VehicleMode(enum.Enum):
    """Modes of the vehicle, with their PX4-style (main, sub) custom-mode encoding on MAVLink.

    IDLE: no control (PX4 MANUAL). HOLD: keep position (AUTO/LOITER). MISSION: fly the active mission
    (AUTO/MISSION). OFFBOARD: follow streamed setpoints. RETURN: back to the origin at the surface
    (AUTO/RTL). SURFACE: failsafe, come up where you are (AUTO/LAND).
    """

    IDLE = (1, 0)
    HOLD = (4, 3)
    MISSION = (4, 4)
    OFFBOARD = (6, 0)
    RETURN = (4, 5)
    SURFACE = (4, 6)

    @property
    def main_mode(self) -> int:
        return self.value[0]

    @property
    def sub_mode(self) -> int:
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        """PX4 HEARTBEAT custom_mode: main mode in bits 16-23, sub mode in bits 24-31."""
        return (self.main_mode << 16) | (self.sub_mode << 24)

    @classmethod
    def from_px4(cls, main: int, sub: int) -> "VehicleMode | None":
        """The mode whose PX4 (main, sub) encoding this is exactly; None for any other pair (a mode we
        do not have is refused, never approximated)."""
        for m in cls:
            if m.main_mode == main and m.sub_mode == sub:
                return m
        return None


@dataclass(frozen=True)
class LoopStats:
    """Control loop health: achieved rate, overruns since start, worst tick duration."""

    rate_hz: float = 0.0
    overruns: int = 0
    max_tick_s: float = 0.0
    load: float = 0.0  # fraction of the tick period used, 0..1


@dataclass(frozen=True)
class TelemetrySnapshot:
    """What the vehicle reports. ``state`` is the 10-tuple (x, y, z, theta, psi, u, v, w, q, r), SI,
    x north, y east, z depth (m) from the origin; or None when there is no navigation solution."""

    state: tuple[float, ...] | None
    mode: VehicleMode
    armed: bool
    nav_valid: bool
    battery_voltage_v: float | None = None
    battery_remaining_pct: int | None = None
    loop: LoopStats = field(default_factory=LoopStats)
    failsafe: bool = False
    #: DroneCAN ESC feedback (autopilot.links.can.dronecan.node.EscTelemetry, thruster order); () without
    escs: tuple = ()


class VehicleInterface(abc.ABC):
    """What the MAVLink server needs from the vehicle. All methods: thread-safe, non-blocking."""

    @abc.abstractmethod
    def telemetry(self) -> TelemetrySnapshot:
        """Latest state, mode, armed flag, nav validity, battery, loop stats."""

    @abc.abstractmethod
    def request_arm(self, arm: bool, force: bool = False) -> int:
        """Arm (True) or disarm; returns a MAV_RESULT (ACCEPTED, DENIED, TEMPORARILY_REJECTED...)."""

    @abc.abstractmethod
    def request_mode(self, mode: VehicleMode) -> int:
        """Switch mode; returns a MAV_RESULT. The server never asks for IDLE while armed (a mode change
        must not change the arming state; disarming is COMPONENT_ARM_DISARM's)."""

    @abc.abstractmethod
    def request_mission_start(self, first_seq: int) -> int:
        """Start the active mission at item ``first_seq``; returns a MAV_RESULT. The server has
        already checked that a mission exists and that ``first_seq`` is a valid index."""

    @abc.abstractmethod
    def mission_running(self) -> bool:
        """True while the vehicle flies the mission (uploads and clears are then DENIED)."""


class StandaloneVehicle(VehicleInterface):
    """A small, real, in-memory vehicle: it arms, switches modes and reports a pose you set.

    Rules: arming needs a valid navigation solution (TEMPORARILY_REJECTED otherwise); MISSION and
    OFFBOARD need the vehicle armed (DENIED otherwise); disarming returns to IDLE. Mission start
    needs the vehicle armed and switches to MISSION. Disarming while a mission runs is allowed (it is
    the operator's stop).
    """

    def __init__(self, state: tuple[float, ...] | None = (0.0,) * 10, nav_valid: bool = True):
        self._lock = threading.Lock()
        self._state = tuple(state) if state is not None else None
        self._nav_valid = nav_valid
        self._armed = False
        self._mode = VehicleMode.IDLE
        self.mission_first_seq: int | None = None
        self._t0 = time.monotonic()

    def set_state(self, state: tuple[float, ...] | None, nav_valid: bool = True) -> None:
        if state is not None:
            state = tuple(float(v) for v in state)
            if len(state) != 10:
                raise ValueError("state must have 10 values")
        with self._lock:
            self._state = state
            self._nav_valid = nav_valid and state is not None and all(math.isfinite(v) for v in state)

    def telemetry(self) -> TelemetrySnapshot:
        with self._lock:
            return TelemetrySnapshot(self._state, self._mode, self._armed, self._nav_valid,
                                     loop=LoopStats(rate_hz=0.0))

    def request_arm(self, arm: bool, force: bool = False) -> int:
        with self._lock:
            if arm:
                if not self._nav_valid and not force:
                    return MAV_RESULT_TEMPORARILY_REJECTED
                if not self._armed:
                    self._armed = True
                    if self._mode == VehicleMode.IDLE:
                        self._mode = VehicleMode.HOLD
            else:
                self._armed = False
                self._mode = VehicleMode.IDLE
            return MAV_RESULT_ACCEPTED

    def request_mode(self, mode: VehicleMode) -> int:
        with self._lock:
            if mode in (VehicleMode.MISSION, VehicleMode.OFFBOARD, VehicleMode.HOLD, VehicleMode.RETURN,
                        VehicleMode.SURFACE) and not self._armed:
                return MAV_RESULT_DENIED
            if mode == VehicleMode.IDLE and self._armed:
                return MAV_RESULT_DENIED  # disarm to go idle
            self._mode = mode
            return MAV_RESULT_ACCEPTED

    def request_mission_start(self, first_seq: int) -> int:
        with self._lock:
            if not self._armed:
                return MAV_RESULT_DENIED
            self._mode = VehicleMode.MISSION
            self.mission_first_seq = first_seq
            return MAV_RESULT_ACCEPTED

    def mission_running(self) -> bool:
        with self._lock:
            return self._armed and self._mode == VehicleMode.MISSION

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> VehicleMode:
        return self._mode
