"""pymavlink as MAVLink 2, for every module that speaks MAVLink (mission client, vehicle server).

Signing and ``mission_type`` need MAVLink 2. pymavlink picks its wire version when ``mavutil`` is
first imported, from ``MAVLINK20``; import ``mavutil`` / ``mavlink`` from here instead, so the
choice is made once, and corrected if something imported ``mavutil`` earlier without it.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402


def ensure_mavlink2() -> None:
    """Reload the dialect as MAVLink 2 if ``mavutil`` was imported before ``MAVLINK20`` was set."""
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
        os.environ["MAVLINK20"] = "1"
        mavutil.set_dialect(mavutil.current_dialect)


ensure_mavlink2()
mavlink = mavutil.mavlink

__all__ = ["ensure_mavlink2", "mavlink", "mavutil"]
