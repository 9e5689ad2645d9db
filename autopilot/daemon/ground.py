"""The daemon's side of the MAVLink contract: a thread-safe vehicle adapter and the ground snapshot.

The MAVLink server calls :class:`DaemonVehicle` from its own threads. Each request is answered at
once from the state the loop last published plus the requests already accepted (so "arm, then
start the mission" in quick succession works), and queued; the loop applies the queue at the start
of its next tick. Nothing here waits for the loop, and the loop never waits for MAVLink.
"""

from __future__ import annotations

import threading
from collections import deque

from autopilot.core.guidance import Waypoint
from autopilot.links.mavlink.vehicle import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    LoopStats,
    TelemetrySnapshot,
    VehicleInterface,
    VehicleMode,
)

from .pilot import GroundInputs, Mode, Request

TO_MAVLINK = {Mode.IDLE: VehicleMode.IDLE, Mode.HOLD: VehicleMode.HOLD, Mode.MISSION: VehicleMode.MISSION,
              Mode.GUIDED: VehicleMode.OFFBOARD, Mode.RETURN: VehicleMode.RETURN, Mode.SURFACE: VehicleMode.SURFACE,
              Mode.FAILSAFE: VehicleMode.SURFACE}
FROM_MAVLINK = {VehicleMode.IDLE: Mode.IDLE, VehicleMode.HOLD: Mode.HOLD, VehicleMode.MISSION: Mode.MISSION,
                VehicleMode.OFFBOARD: Mode.GUIDED, VehicleMode.RETURN: Mode.RETURN, VehicleMode.SURFACE: Mode.SURFACE}


class DaemonVehicle(VehicleInterface):
    """:class:`VehicleInterface` backed by the daemon loop (see module docstring)."""

    def __init__(self, has_builtin_reference: bool = False) -> None:
        #: the daemon flies a configured reference scenario on mission start (no waypoint list needed)
        self.has_builtin_reference = has_builtin_reference
        self._lock = threading.Lock()
        self._queue: deque[Request] = deque()
        self._telemetry = TelemetrySnapshot(None, VehicleMode.IDLE, False, False)
        self._armed = False  #: as published, plus accepted requests
        self._mode = Mode.IDLE
        self._nav_ok = False
        self._escs: tuple = ()

    # --- called by the loop --------------------------------------------------------------------------
    def publish(self, state, mode: Mode, armed: bool, nav_ok: bool, failsafe: bool, loop: LoopStats,
                escs: tuple | None = None) -> None:
        """``escs``: new ESC feedback (None: keep the last)."""
        with self._lock:
            if escs is not None:
                self._escs = escs
            self._telemetry = TelemetrySnapshot(state, TO_MAVLINK[mode], armed, nav_ok, loop=loop, failsafe=failsafe,
                                                escs=self._escs)
            self._nav_ok = nav_ok
            if not self._queue:  # no request in flight: the loop's word is the truth
                self._armed, self._mode = armed, mode

    def take_requests(self) -> list[Request]:
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
            return out

    # --- called by MAVLink threads -------------------------------------------------------------------
    def telemetry(self) -> TelemetrySnapshot:
        with self._lock:
            return self._telemetry

    def request_arm(self, arm: bool, force: bool = False) -> int:
        with self._lock:
            if arm:
                if not self._nav_ok:
                    return MAV_RESULT_TEMPORARILY_REJECTED  # no valid nav state: stays disarmed
                if not self._armed:
                    self._queue.append(Request("arm"))
                    self._armed, self._mode = True, Mode.HOLD
            else:
                self._queue.append(Request("disarm"))
                self._armed, self._mode = False, Mode.IDLE
            return MAV_RESULT_ACCEPTED

    def request_mode(self, mode: VehicleMode) -> int:
        target = FROM_MAVLINK.get(mode)
        with self._lock:
            if target is None:
                return MAV_RESULT_DENIED
            if target == Mode.IDLE:
                self._queue.append(Request("disarm"))
                self._armed, self._mode = False, Mode.IDLE
                return MAV_RESULT_ACCEPTED
            if not self._armed:
                return MAV_RESULT_DENIED
            self._queue.append(Request("mode", target))
            self._mode = target
            return MAV_RESULT_ACCEPTED

    def request_mission_start(self, first_seq: int) -> int:
        with self._lock:
            if not self._armed:
                return MAV_RESULT_DENIED
            self._queue.append(Request("start", Mode.MISSION, first_seq))
            self._mode = Mode.MISSION
            return MAV_RESULT_ACCEPTED

    def mission_running(self) -> bool:
        with self._lock:
            return self._armed and self._mode == Mode.MISSION


class GroundReader:
    """Snapshots of what the MAVLink server holds, for the loop (lock-free reads of immutable objects).

    The waypoint list is converted to guidance waypoints once per accepted mission (version and
    revision), not every tick.
    """

    def __init__(self, server) -> None:
        self.server = server
        self._key = None
        self._waypoints: tuple[Waypoint, ...] = ()

    def read(self) -> GroundInputs:
        server = self.server
        if server is None:
            return GroundInputs()
        active = server.active_mission()
        key = (active.version, getattr(active, "revision", None))
        if key != self._key:
            self._key = key
            self._waypoints = tuple(Waypoint(w.north_m, w.east_m, w.depth_m, w.acceptance_radius_m, w.speed_mps, w.seq)
                                    for w in active.waypoints)
        return GroundInputs(active.version, self._waypoints, server.latest_setpoint(), server.setpoint_age(),
                            server.gcs_heartbeat_age())
