"""Offboard setpoints (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`):
SET_POSITION_TARGET_LOCAL_NED, checked field by field, published as an immutable :class:`Setpoint`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from mission import fence as geofence
from mission import model as mm
from mission.mavlink2 import mavlink


# SET_POSITION_TARGET type_mask bits
TM_X, TM_Y, TM_Z = 1, 2, 4
TM_VX, TM_VY, TM_VZ = 8, 16, 32
TM_YAW, TM_YAW_RATE = 1024, 2048


@dataclass(frozen=True)
class Setpoint:
    """A SET_POSITION_TARGET_LOCAL_NED, field by field (None = ignored by type_mask). NED, SI;
    z/depth positive down. ``received_s`` is ``time.monotonic()`` at reception."""

    north_m: float | None
    east_m: float | None
    depth_m: float | None
    vn_mps: float | None
    ve_mps: float | None
    vd_mps: float | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None
    type_mask: int
    time_boot_ms: int
    received_s: float
    source: tuple[int, int]


class SetpointProtocol:
    """The latest accepted setpoint, for the daemon (lock-free read)."""

    _setpoint_fence: tuple = (None, None)  #: (the fence list, its Geofence) the last check used

    def latest_setpoint(self) -> Setpoint | None:
        return self._setpoint

    def setpoint_age(self) -> float | None:
        sp = self._setpoint
        return None if sp is None else time.monotonic() - sp.received_s

    # -- setpoints -----------------------------------------------------------------------------
    def _on_set_position_target(self, msg, src) -> None:
        tm = msg.type_mask
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return self._reject_setpoint(f"setpoint frame {msg.coordinate_frame} unsupported")

        def f(bit, v):
            return None if tm & bit else float(v)

        vals = (f(TM_X, msg.x), f(TM_Y, msg.y), f(TM_Z, msg.z), f(TM_VX, msg.vx), f(TM_VY, msg.vy),
                f(TM_VZ, msg.vz), f(TM_YAW, msg.yaw), f(TM_YAW_RATE, msg.yaw_rate))
        if any(v is not None and not math.isfinite(v) for v in vals):
            return self._reject_setpoint("setpoint with a non-finite value")
        if all(v is None for v in vals):
            return self._reject_setpoint("setpoint ignores every field")
        n, e, d, vn, ve, vd, yaw, yr = vals
        if d is not None:
            if d > self.params.get("LIM_DEPTH_MAX"):
                return self._reject_setpoint(f"setpoint depth {d:g} m below the limit")
            d = max(0.0, d)
        if n is not None and e is not None:
            why = self._position_refusal(n, e, d if d is not None else 0.0)
            if why is not None:
                return self._reject_setpoint(why)
        vmax = self.params.get("GUI_SPD_MAX")
        if math.sqrt(sum((v or 0.0) ** 2 for v in (vn, ve, vd))) > vmax + 1e-6:
            return self._reject_setpoint(f"setpoint speed above {vmax:g} m/s")
        self._setpoint = Setpoint(n, e, d, vn, ve, vd, yaw, yr, tm, msg.time_boot_ms, time.monotonic(), src)

    def _position_refusal(self, north_m: float, east_m: float, depth_m: float) -> str | None:
        """Why a position target may not be flown to: beyond LIM_RANGE_MAX from the origin, or where
        the stored fence forbids (the fence failsafe would only turn the vehicle back)."""
        range_max = self.params.get("LIM_RANGE_MAX")
        if math.hypot(north_m, east_m) > range_max:
            return f"setpoint {math.hypot(north_m, east_m):.3g} m out: LIM_RANGE_MAX {range_max:g} m"
        fence_list = self.fence()
        if self._setpoint_fence[0] is not fence_list:  # rebuilt only when a new fence is stored
            try:
                g = geofence.from_mission(fence_list, self.config.origin)
            except mm.ValidationError:
                g = None  # a stored fence is valid (checked at upload); never refuse on a broken one
            self._setpoint_fence = (fence_list, g)
        g = self._setpoint_fence[1]
        why = g.breach(north_m, east_m, depth_m) if g is not None and not g.empty else None
        return None if why is None else f"setpoint refused: fence {geofence._short(why)}"

    def _reject_setpoint(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_statustext_reject > 1.0:
            self._last_statustext_reject = now
            self._status(text[:50], mavlink.MAV_SEVERITY_WARNING)

    #: message type -> handler, merged into MavlinkServer._handlers
    SETPOINT_HANDLERS = {
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target,
    }
