"""MAVLink ESC_INFO (290) and ESC_STATUS (291), which QGroundControl shows, from the DroneCAN ESC feedback.

pymavlink 2.4.50 ships a common dialect without these two messages, so they are defined here as
pymavlink messages (the layout and CRC extra of the MAVLink common.xml definition; the tests derive
both from that XML with pymavlink's own parser) and registered in the dialect, so any pymavlink
connection of this process encodes and decodes them. Four ESCs a message: ``index`` is the first.
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

from mission.mavlink2 import mavlink

MSG_ID_ESC_INFO, MSG_ID_ESC_STATUS = 290, 291
ESC_CONNECTION_TYPE_CAN = 4
ESC_FAILURE_GENERIC = 64
INT16_MAX = 32767


class EscInfoMessage(mavlink.MAVLink_message):
    """ESC_INFO: per 4 ESCs online bits, failure flags, error counts, temperatures [cdegC]."""

    id = MSG_ID_ESC_INFO
    msgname = "ESC_INFO"
    fieldnames = ["index", "time_usec", "counter", "count", "connection_type", "info", "failure_flags",
                  "error_count", "temperature"]
    ordered_fieldnames = ["time_usec", "error_count", "counter", "failure_flags", "temperature", "index", "count",
                          "connection_type", "info"]
    fieldtypes = ["uint8_t", "uint64_t", "uint16_t", "uint8_t", "uint8_t", "uint8_t", "uint16_t", "uint32_t",
                  "int16_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name = {"time_usec": "us", "temperature": "cdegC"}
    native_format = bytearray(b"<QIHHhBBBB")
    orders = [5, 0, 2, 6, 7, 8, 3, 1, 4]
    lengths = [1, 4, 1, 4, 4, 1, 1, 1, 1]
    array_lengths = [0, 4, 0, 4, 4, 0, 0, 0, 0]
    crc_extra = 251
    unpacker = struct.Struct("<Q4IH4H4hBBBB")
    instance_field = "index"
    instance_offset = 42

    def __init__(self, index, time_usec, counter, count, connection_type, info, failure_flags, error_count,
                 temperature):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field, self._instance_offset = self.instance_field, self.instance_offset
        self.index, self.time_usec, self.counter, self.count = index, time_usec, counter, count
        self.connection_type, self.info = connection_type, info
        self.failure_flags, self.error_count, self.temperature = failure_flags, error_count, temperature

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_usec, *self.error_count, self.counter, *self.failure_flags, *self.temperature, self.index,
            self.count, self.connection_type, self.info), force_mavlink1=force_mavlink1)


class EscStatusMessage(mavlink.MAVLink_message):
    """ESC_STATUS: per 4 ESCs rpm, voltage [V], current [A]."""

    id = MSG_ID_ESC_STATUS
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = "index"
    instance_offset = 56

    def __init__(self, index, time_usec, rpm, voltage, current):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field, self._instance_offset = self.instance_field, self.instance_offset
        self.index, self.time_usec, self.rpm, self.voltage, self.current = index, time_usec, rpm, voltage, current

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_usec, *self.rpm, *self.voltage, *self.current, self.index), force_mavlink1=force_mavlink1)


def register() -> None:
    """Make this process's pymavlink dialect know both messages (idempotent)."""
    for cls in (EscInfoMessage, EscStatusMessage):
        mavlink.mavlink_map.setdefault(cls.id, cls)


register()


def _groups(escs: Sequence) -> list[tuple[int, list]]:
    return [(i, list(escs[i:i + 4])) for i in range(0, len(escs), 4)]


def _pad(values: list, fill) -> list:
    return values + [fill] * (4 - len(values))


def _finite(v: float, scale: float = 1.0, offset: float = 0.0, missing=0.0):
    return (v + offset) * scale if math.isfinite(v) else missing


def esc_status_messages(escs: Sequence, time_usec: int) -> list[EscStatusMessage]:
    """ESC_STATUS messages for :class:`~autopilot.links.can.dronecan.node.EscTelemetry` entries (MAVLink
    index = position in the list, i.e. the layout's thruster order)."""
    out = []
    for first, group in _groups(escs):
        out.append(EscStatusMessage(first, time_usec, _pad([int(e.rpm) for e in group], 0),
                                    _pad([_finite(e.voltage_v) for e in group], 0.0),
                                    _pad([_finite(e.current_a) for e in group], 0.0)))
    return out


def esc_info_messages(escs: Sequence, time_usec: int) -> list[EscInfoMessage]:
    """ESC_INFO messages: online bits, GENERIC failure for an ESC reporting errors, errors, temperatures."""
    out = []
    for first, group in _groups(escs):
        info = sum(1 << k for k, e in enumerate(group) if e.online)
        flags = [ESC_FAILURE_GENERIC if e.fault else 0 for e in group]
        temps = [int(round(_finite(e.temperature_k, 100.0, -273.15, INT16_MAX))) for e in group]
        out.append(EscInfoMessage(first, time_usec, min(max((e.reports for e in group), default=0), 0xFFFF),
                                  len(escs), ESC_CONNECTION_TYPE_CAN, info, _pad(flags, 0),
                                  _pad([min(e.error_count, 0xFFFFFFFF) for e in group], 0),
                                  _pad([max(-32768, min(INT16_MAX, t)) for t in temps], INT16_MAX)))
    return out
