"""MAVLink 2 vehicle side (pymavlink): telemetry, mission protocol, parameters, commands, setpoints.

* :mod:`.vehicle`: :class:`VehicleInterface` (what the server needs from the daemon),
  :class:`StandaloneVehicle` (a simple in-memory vehicle), :class:`VehicleMode`.
* :mod:`.server`: :class:`MavlinkServer`, :class:`ServerConfig` (threads, protocol handling).
* ``python -m autopilot.links.mavlink --connect udpin:127.0.0.1:14550 --state-dir DIR`` serves the
  standalone vehicle.
"""

from autopilot.links.mavlink.vehicle import (  # noqa: F401
    LoopStats, StandaloneVehicle, TelemetrySnapshot, VehicleInterface, VehicleMode,
)


def __getattr__(name):  # lazy: importing the server pulls in pymavlink
    if name in ("MavlinkServer", "ServerConfig", "ActiveMission", "Setpoint", "load_signing_key"):
        from autopilot.links.mavlink import server
        return getattr(server, name)
    raise AttributeError(name)
