"""The DroneCAN data types the autopilot sends and takes in, written out by hand from their DSDL.

Each type is its data type ID (DTID), its signature (the transfer CRC seed) and a pair of
functions payload <-> values. The tests check every one byte for byte against the ``dronecan``
package, which parses the DSDL itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .codec import BitReader, BitWriter

# DTIDs and signatures (uavcan.* standard types; ardupilot.indication.SafetyState is a vendor type)
RAW_COMMAND = (1030, 0x217F5C87D7EC951D)        #: uavcan.equipment.esc.RawCommand
ESC_STATUS = (1034, 0xA9AF28AEA2FBB254)         #: uavcan.equipment.esc.Status
ARRAY_COMMAND = (1010, 0xD8A7486238EC3AF3)      #: uavcan.equipment.actuator.ArrayCommand
ACTUATOR_STATUS = (1011, 0x5E9BBA44FAF1EA04)    #: uavcan.equipment.actuator.Status
ARMING_STATUS = (1100, 0x8700F375556A8003)      #: uavcan.equipment.safety.ArmingStatus
SAFETY_STATE = (20000, 0xE965701A95A1A6A1)      #: ardupilot.indication.SafetyState
NODE_STATUS = (341, 0x0F0868D0C1A7C6F1)         #: uavcan.protocol.NodeStatus
GET_NODE_INFO = (1, 0xEE468A8121C46A9E)         #: uavcan.protocol.GetNodeInfo (service)

RAW_COMMAND_MAX = 8191  #: full forward; -8191 full reverse (ArduPilot and AP_Periph never send -8192)
MAX_ESCS, MAX_ACTUATORS = 20, 15
COMMAND_TYPE_UNITLESS = 0
HEALTH_OK, HEALTH_WARNING, HEALTH_ERROR, HEALTH_CRITICAL = 0, 1, 2, 3
MODE_OPERATIONAL, MODE_INITIALIZATION, MODE_MAINTENANCE, MODE_SOFTWARE_UPDATE, MODE_OFFLINE = 0, 1, 2, 3, 7
ARMING_DISARMED, ARMING_FULLY_ARMED = 0, 255
SAFETY_ON, SAFETY_OFF = 0, 255


def encode_raw_command(cmd: Sequence[int]) -> bytes:
    """esc.RawCommand: int14[<=20] cmd, tail array (no length prefix)."""
    w = BitWriter()
    for v in cmd[:MAX_ESCS]:
        w.int(v, 14)
    return w.payload()


def decode_raw_command(payload: bytes) -> list[int]:
    r = BitReader(payload)
    out = []
    while r.left >= 14:
        out.append(r.int(14))
    return out


def encode_array_command(commands: Sequence[tuple[int, int, float]]) -> bytes:
    """actuator.ArrayCommand: Command[<=15] (uint8 actuator_id, uint8 command_type, float16 value), tail array."""
    w = BitWriter()
    for actuator_id, command_type, value in commands[:MAX_ACTUATORS]:
        w.uint(actuator_id, 8).uint(command_type, 8).float16(value)
    return w.payload()


def decode_array_command(payload: bytes) -> list[tuple[int, int, float]]:
    r = BitReader(payload)
    out = []
    while r.left >= 32:
        out.append((r.uint(8), r.uint(8), r.float16()))
    return out


def encode_u8(value: int) -> bytes:
    """ArmingStatus and SafetyState: one uint8 status."""
    return BitWriter().uint(value, 8).payload()


def decode_u8(payload: bytes) -> int:
    return BitReader(payload).uint(8)


@dataclass(frozen=True)
class NodeStatus:
    uptime_sec: int
    health: int = HEALTH_OK
    mode: int = MODE_OPERATIONAL
    sub_mode: int = 0
    vendor_specific_status_code: int = 0


def encode_node_status(s: NodeStatus) -> bytes:
    return (BitWriter().uint(s.uptime_sec, 32).uint(s.health, 2).uint(s.mode, 3).uint(s.sub_mode, 3)
            .uint(s.vendor_specific_status_code, 16).payload())


def _read_node_status(r: BitReader) -> NodeStatus:
    return NodeStatus(r.uint(32), r.uint(2), r.uint(3), r.uint(3), r.uint(16))


def decode_node_status(payload: bytes) -> NodeStatus:
    return _read_node_status(BitReader(payload))


@dataclass(frozen=True)
class NodeInfo:
    """The GetNodeInfo response: status, software and hardware version, 16-byte unique ID, name."""

    status: NodeStatus
    name: str
    unique_id: bytes = bytes(16)
    software_version: tuple[int, int] = (0, 0)
    vcs_commit: int = 0
    hardware_version: tuple[int, int] = (0, 0)


def encode_node_info(info: NodeInfo) -> bytes:
    s = info.status
    w = (BitWriter().uint(s.uptime_sec, 32).uint(s.health, 2).uint(s.mode, 3).uint(s.sub_mode, 3)
         .uint(s.vendor_specific_status_code, 16))
    optional_flags = 1 if info.vcs_commit else 0  # OPTIONAL_FIELD_FLAG_VCS_COMMIT
    w.uint(info.software_version[0], 8).uint(info.software_version[1], 8).uint(optional_flags, 8)
    w.uint(info.vcs_commit, 32).uint(0, 64)  # image_crc: not given
    w.uint(info.hardware_version[0], 8).uint(info.hardware_version[1], 8).raw(info.unique_id[:16].ljust(16, b"\0"))
    w.uint(0, 8)  # certificate_of_authenticity: empty (8-bit length prefix, not the last field)
    w.raw(info.name.encode("ascii")[:80])  # the last array: no length prefix
    return w.payload()


def decode_node_info(payload: bytes) -> NodeInfo:
    r = BitReader(payload)
    status = _read_node_status(r)
    sw = (r.uint(8), r.uint(8))
    r.uint(8)
    commit = r.uint(32)
    r.uint(64)
    hw = (r.uint(8), r.uint(8))
    uid = r.raw(16)
    r.raw(r.uint(8))
    name = r.raw(r.left // 8).decode("ascii", "replace")
    return NodeInfo(status, name, uid, sw, commit, hw)


@dataclass(frozen=True)
class EscStatus:
    """esc.Status, SI units (NaN: not reported). ``rpm`` has the command's sign."""

    error_count: int
    voltage_v: float
    current_a: float
    temperature_k: float
    rpm: int
    power_rating_pct: int
    esc_index: int


def encode_esc_status(s: EscStatus) -> bytes:
    return (BitWriter().uint(s.error_count, 32).float16(s.voltage_v).float16(s.current_a).float16(s.temperature_k)
            .int(s.rpm, 18).uint(s.power_rating_pct, 7).uint(s.esc_index, 5).payload())


def decode_esc_status(payload: bytes) -> EscStatus:
    r = BitReader(payload)
    return EscStatus(r.uint(32), r.float16(), r.float16(), r.float16(), r.int(18), r.uint(7), r.uint(5))


@dataclass(frozen=True)
class ActuatorStatus:
    """actuator.Status: position [rad or m], force, speed (NaN: unknown); power 127 = unknown."""

    actuator_id: int
    position: float
    force: float = math.nan
    speed: float = math.nan
    power_rating_pct: int = 127


def encode_actuator_status(s: ActuatorStatus) -> bytes:
    return (BitWriter().uint(s.actuator_id, 8).float16(s.position).float16(s.force).float16(s.speed).void(1)
            .uint(s.power_rating_pct, 7).payload())


def decode_actuator_status(payload: bytes) -> ActuatorStatus:
    r = BitReader(payload)
    aid, pos, force, speed = r.uint(8), r.float16(), r.float16(), r.float16()
    r.void(1)
    return ActuatorStatus(aid, pos, force, speed, r.uint(7))


def _array_command_fields(payload: bytes) -> dict:
    cmds = decode_array_command(payload)
    return {"actuator_id": [c[0] for c in cmds], "command_type": [c[1] for c in cmds],
            "command_value": [c[2] for c in cmds]}


def _fields(decode):
    return lambda payload: dict(vars(decode(payload)))


#: What a bus log shows of each message type: (dtid, is_service) -> (name, signature, the payload's
#: fields as plain values, the fields' JSON types). GetNodeInfo (a service) is left out.
LOG_TYPES = {
    (RAW_COMMAND[0], False): ("esc.RawCommand", RAW_COMMAND[1], lambda p: {"cmd": decode_raw_command(p)},
                              {"cmd": "array"}),
    (ARRAY_COMMAND[0], False): ("actuator.ArrayCommand", ARRAY_COMMAND[1], _array_command_fields,
                                {"actuator_id": "array", "command_type": "array", "command_value": "array"}),
    (ESC_STATUS[0], False): ("esc.Status", ESC_STATUS[1], _fields(decode_esc_status),
                             {f: "number" for f in EscStatus.__dataclass_fields__}),
    (ACTUATOR_STATUS[0], False): ("actuator.Status", ACTUATOR_STATUS[1], _fields(decode_actuator_status),
                                  {f: "number" for f in ActuatorStatus.__dataclass_fields__}),
    (ARMING_STATUS[0], False): ("safety.ArmingStatus", ARMING_STATUS[1], lambda p: {"status": decode_u8(p)},
                                {"status": "number"}),
    (SAFETY_STATE[0], False): ("indication.SafetyState", SAFETY_STATE[1], lambda p: {"status": decode_u8(p)},
                               {"status": "number"}),
    (NODE_STATUS[0], False): ("protocol.NodeStatus", NODE_STATUS[1], _fields(decode_node_status),
                              {f: "number" for f in NodeStatus.__dataclass_fields__}),
}
