"""DroneCAN (UAVCAN v0) actuators: stock CAN ESCs and servos beside the DBC nav frames (docs/guides/dronecan.md).

Modules: :mod:`.codec` (bits, CRC, framing, reassembly), :mod:`.messages` (the data types),
:mod:`.profile` (``can.dronecan`` config: ESC indices, thrust curves, servo IDs), :mod:`.node` (the
autopilot's node, no I/O), :mod:`.link` (:class:`~.link.DroneCanVehicleLink`), :mod:`.peer` (ESC/servo
nodes built with the ``dronecan`` package: tests and SIL), :mod:`.tools` (``auv-can``). Nothing here
imports ``dronecan`` except :mod:`.peer`.
"""
