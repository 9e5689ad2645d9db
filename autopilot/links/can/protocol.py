"""The vehicle-bus protocol: frame groups defined in ``auv.dbc``, packed with cantools.

The DBC file next to this module is the single definition of the wire format (identifiers,
bit positions, scaling, accepted ranges, and the reasons for each choice in its ``CM_``
comments), so a capture can be read by any CAN tool. This module turns it into *frame
groups*: one logical sample spread over several classic (8-byte) CAN frames.

=========  ===============  ===========================  ====================================
group      identifiers      direction                    content
=========  ===============  ===========================  ====================================
``cmd``    0x080 - 0x083    autopilot -> vehicle         echoed tick, flags, 6 thrusts, 4 fins
``nav``    0x100 - 0x106    vehicle / SIL -> autopilot   tick, status, time of validity, state
``status`` 0x180 - 0x182    autopilot -> vehicle         mode, armed, faults, loop, rejections
=========  ===============  ===========================  ====================================

Every frame: data bits 0-51, a 4-bit rolling ``Counter`` (bits 52-55, identical in all frames
of one group, +1 modulo 16 per group) and a ``CRC`` in byte 7 (CRC-8 SAE J1850 over the
2-byte little-endian identifier and bytes 0-6). In scaled signals (those with a unit) the
most negative raw value (signed) or all ones (unsigned) means *not available*: NaN is encoded
as that sentinel and decoded back to NaN, which receivers reject as non-finite.

Values are plain dicts keyed by the DBC signal names (``X``, ``Psi``, ``Tick``, ``Thrust0``...);
signal names are unique inside a group. :class:`GroupCodec` does the work; cantools packs the
bits (scaling is applied here, from the DBC's factors, so the sentinel and the range checks
are exact on raw integers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

import cantools

DBC_PATH = Path(__file__).with_name("auv.dbc")

#: Frame length of every protocol frame (classic CAN).
FRAME_LEN = 8

#: Group name -> ordered frame names (the order frames are sent in).
GROUP_FRAMES: dict[str, tuple[str, ...]] = {
    "cmd": ("CMD_TICK", "CMD_THRUST_A", "CMD_THRUST_B", "CMD_FIN"),
    "nav": ("NAV_TICK", "NAV_TIME", "NAV_X_U", "NAV_Y_V", "NAV_Z_W", "NAV_THETA_Q", "NAV_PSI_R"),
    "status": ("AP_STATUS", "AP_LOOP", "AP_RX_REJECTS"),
}

#: Identifier ranges (for receive filters): group -> (base id, mask). Every id of a group
#: matches ``id & mask == base``; undefined ids inside a range count as ``unknown_id``.
GROUP_FILTERS: dict[str, tuple[int, int]] = {
    "cmd": (0x080, 0x7F0),
    "nav": (0x100, 0x7F0),
    "status": (0x180, 0x7F0),
}

#: Nav signal names in the order of :data:`autopilot.core.params.STATE_NAMES`.
NAV_STATE_SIGNALS: tuple[str, ...] = ("X", "Y", "Z", "Theta", "Psi", "U", "V", "W", "Q", "R")
#: Signals whose not-available value is legitimate (AP_STATUS.NavAge: no valid sample yet).
NULLABLE_SIGNALS = frozenset({"NavAge"})
#: Number of thruster and fin slots in the CMD group.
N_THRUST_SLOTS = 6
N_FIN_SLOTS = 4

# CMD_TICK.CmdFlags bits
CMD_ENABLE = 0x01
CMD_SATURATED = 0x02
CMD_FAILSAFE = 0x04

# NAV_TICK.NavStatus bits
NAV_POSITION_VALID = 0x01
NAV_ATTITUDE_VALID = 0x02
NAV_VELOCITY_VALID = 0x04
NAV_SIMULATED = 0x08
NAV_ALL_VALID = NAV_POSITION_VALID | NAV_ATTITUDE_VALID | NAV_VELOCITY_VALID

# AP_STATUS.Faults bits
FAULT_NAV_STALE = 0x0001
FAULT_NAV_REJECTED = 0x0002
FAULT_ALLOCATION_SATURATED = 0x0004
FAULT_LOOP_OVERRUN = 0x0008
FAULT_CAN_TX = 0x0010
FAULT_CONFIG = 0x0020
FAULT_MISSION = 0x0040
FAULT_WATCHDOG = 0x0080

#: AP_STATUS.Mode values (the DBC's value table).
MODES: dict[str, int] = {"BOOT": 0, "IDLE": 1, "MISSION": 2, "GUIDED": 3, "HOLD": 4, "FAILSAFE": 5, "RETURN": 6,
                         "SURFACE": 7, "UNKNOWN": 15}


# ---------------------------------------------------------------------------------------------
# CRC-8 SAE J1850
# ---------------------------------------------------------------------------------------------

def _crc8_table(poly: int = 0x1D) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc8_table()


def crc8_j1850(data: Iterable[int], crc: int = 0xFF) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final xor 0xFF) of ``data``."""
    table = _CRC_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ 0xFF


def frame_crc(frame_id: int, data: bytes | bytearray) -> int:
    """The CRC byte of a protocol frame: over the id (2 bytes LE) and data bytes 0-6."""
    table = _CRC_TABLE
    crc = table[0xFF ^ (frame_id & 0xFF)]
    crc = table[crc ^ ((frame_id >> 8) & 0xFF)]
    for b in data[:7]:
        crc = table[crc ^ b]
    return crc ^ 0xFF


# ---------------------------------------------------------------------------------------------
# Frame and group specifications
# ---------------------------------------------------------------------------------------------

class EncodeError(ValueError):
    """A value that cannot be put on the wire (out of the DBC range, wrong type, missing)."""


@dataclass(frozen=True)
class SignalSpec:
    name: str
    scale: float
    offset: float
    minimum: float
    maximum: float
    signed: bool
    length: int
    physical: bool  #: has a unit: NaN <-> sentinel, range-checked as a float
    raw_min: int
    raw_max: int
    sentinel: int | None
    nullable: bool = False  #: NaN (not available) is a legitimate value, not a fault

    @classmethod
    def from_cantools(cls, sig) -> "SignalSpec":
        signed = bool(sig.is_signed)
        length = int(sig.length)
        raw_min = -(1 << (length - 1)) if signed else 0
        raw_max = (1 << (length - 1)) - 1 if signed else (1 << length) - 1
        physical = bool(sig.unit)
        sentinel = None
        if physical:
            sentinel = raw_min if signed else raw_max
        minimum = float(sig.minimum) if sig.minimum is not None else raw_min * sig.scale + sig.offset
        maximum = float(sig.maximum) if sig.maximum is not None else raw_max * sig.scale + sig.offset
        return cls(sig.name, float(sig.scale), float(sig.offset), minimum, maximum, signed, length,
                   physical, raw_min, raw_max, sentinel, sig.name in NULLABLE_SIGNALS)

    def __post_init__(self) -> None:
        # precomputed: the integer 1/scale of decimal resolutions (exact scaling: 0.1 stays 0.1),
        # the raw bounds of [minimum, maximum] and half a resolution step of tolerance
        inv = 1.0 / self.scale
        inv_int = int(round(inv)) if abs(inv - round(inv)) < 1e-9 * inv else 0
        object.__setattr__(self, "_inv", inv_int)
        object.__setattr__(self, "_half", 0.5 * self.scale)
        g_lo, g_hi = self._grid(self.minimum), self._grid(self.maximum)
        object.__setattr__(self, "_raw_lo", int(round(g_lo)) if abs(g_lo - round(g_lo)) < 0.01 else math.ceil(g_lo))
        object.__setattr__(self, "_raw_hi", int(round(g_hi)) if abs(g_hi - round(g_hi)) < 0.01 else math.floor(g_hi))

    def _grid(self, v: float) -> float:
        """(v - offset) / scale, exact for decimal resolutions (multiply by the integer 1/scale)."""
        if self._inv:
            return (v - self.offset) * self._inv
        return (v - self.offset) / self.scale

    def to_raw(self, value: float) -> int:
        """Physical value -> raw integer (round to nearest); NaN -> sentinel. Raises EncodeError."""
        if self.physical:
            v = float(value)
            if v != v:
                return self.sentinel  # type: ignore[return-value]
            if not (self.minimum <= v <= self.maximum):
                # tolerate float noise at the edges of a range (half a resolution step)
                if not (self.minimum - self._half <= v <= self.maximum + self._half):
                    raise EncodeError(f"{self.name}={v!r} outside [{self.minimum}, {self.maximum}]")
            raw = round(self._grid(v))
            if raw < self._raw_lo:
                return self._raw_lo
            if raw > self._raw_hi:
                return self._raw_hi
            return raw
        if isinstance(value, bool):
            value = int(value)
        if not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise EncodeError(f"{self.name}: expected an integer, got {value!r}")
        if not (self.minimum <= value <= self.maximum):
            raise EncodeError(f"{self.name}={value!r} outside [{int(self.minimum)}, {int(self.maximum)}]")
        return value

    def from_raw(self, raw: int) -> float | int:
        if self.physical:
            if raw == self.sentinel:
                return math.nan
            if self._inv:
                return raw / self._inv + self.offset
            return raw * self.scale + self.offset
        return raw

    def in_range(self, value: float | int) -> bool:
        if self.physical:
            # half a step of tolerance: the decoded value of an edge raw value may differ from
            # the DBC's decimal bound in the last float bit
            return self.minimum - self._half <= value <= self.maximum + self._half
        return self.minimum <= value <= self.maximum


class FrameSpec:
    """One frame of a group: its cantools message and data signals (Counter/CRC excluded)."""

    def __init__(self, message) -> None:
        self.message = message
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        if message.length != FRAME_LEN:
            raise ValueError(f"{self.name}: DBC length {message.length}, protocol frames are 8 bytes")
        self.signals: tuple[SignalSpec, ...] = tuple(
            SignalSpec.from_cantools(s) for s in message.signals if s.name not in ("Counter", "CRC"))
        names = {s.name for s in message.signals}
        if not {"Counter", "CRC"} <= names:
            raise ValueError(f"{self.name}: needs Counter and CRC signals")
        # Bit layout read from the DBC once; packing is then plain integer arithmetic (cantools'
        # own pack/unpack costs ~6 us a frame, this ~1 us). Little-endian (Intel) signals only,
        # which is what auv.dbc uses; anything else keeps the cantools path.
        self._bits = None
        if all(sig.byte_order == "little_endian" for sig in message.signals):
            self._bits = tuple((sig.name, int(sig.start), int(sig.length), bool(sig.is_signed))
                               for sig in message.signals)
        # The hot paths (encode, decode_checked) read one flat tuple per signal instead of calling
        # SignalSpec methods per signal; they apply exactly SignalSpec's to_raw / from_raw /
        # in_range rules (tests check them against each other and against cantools).
        bits = {name: (start, length) for name, start, length, _ in (self._bits or ())}
        self._fast = self._bits is not None and bits.get("CRC") == (56, 8)
        if self._fast:
            self._counter_start, counter_len = bits["Counter"]
            self._counter_mask = (1 << counter_len) - 1
            self._enc = tuple(
                (sg.name, bits[sg.name][0], (1 << sg.length) - 1, sg.physical, sg._inv, sg.scale, sg.offset,
                 sg.minimum, sg.maximum, sg._half, sg._raw_lo, sg._raw_hi, sg.sentinel, sg)
                for sg in self.signals)
            self._dec = tuple(
                (sg.name, bits[sg.name][0], (1 << sg.length) - 1, (1 << (sg.length - 1)) if sg.signed else 0,
                 sg.physical, sg.sentinel, sg.nullable, sg._inv, sg.scale, sg.offset,
                 sg.minimum - sg._half if sg.physical else sg.minimum,
                 sg.maximum + sg._half if sg.physical else sg.maximum)
                for sg in self.signals)

    def encode(self, values: Mapping[str, float | int], counter: int) -> bytes:
        """Physical values -> 8 data bytes with counter and CRC. Raises EncodeError."""
        if not self._fast:
            return self._encode_generic(values, counter)
        word = (counter & self._counter_mask) << self._counter_start
        for name, start, mask, physical, inv, scale, offset, lo, hi, half, raw_lo, raw_hi, sentinel, sg in self._enc:
            try:
                v = values[name]
            except KeyError:
                raise EncodeError(f"{self.name}: missing signal {name}") from None
            if not physical:
                raw = sg.to_raw(v)  # integers: the type checks live there
            else:
                v = float(v)
                if v != v:
                    raw = sentinel
                else:
                    if not lo <= v <= hi and not lo - half <= v <= hi + half:
                        raise EncodeError(f"{name}={v!r} outside [{lo}, {hi}]")
                    raw = round((v - offset) * inv) if inv else round((v - offset) / scale)
                    if raw < raw_lo:
                        raw = raw_lo
                    elif raw > raw_hi:
                        raw = raw_hi
            word |= (raw & mask) << start
        head = word.to_bytes(8, "little")[:7]
        return head + bytes((frame_crc(self.frame_id, head),))

    def decode_checked(self, data: bytes | bytearray) -> tuple[int, dict | str]:
        """8 data bytes -> (counter, physical values), or (counter, rejection reason) when a
        value is ``non_finite`` or ``out_of_range`` (the rules of :class:`GroupReceiver`). The
        CRC is not checked here."""
        if not self._fast:
            return self._decode_checked_generic(data)
        word = int.from_bytes(data, "little")
        counter = (word >> self._counter_start) & self._counter_mask
        values = {}
        for name, start, mask, sign_bit, physical, sentinel, nullable, inv, scale, offset, lo, hi in self._dec:
            r = (word >> start) & mask
            if sign_bit and r & sign_bit:
                r -= mask + 1
            if physical:
                if r == sentinel:
                    if nullable:
                        values[name] = math.nan
                        continue
                    return counter, "non_finite"
                v = r / inv + offset if inv else r * scale + offset
            else:
                v = r
            if not lo <= v <= hi:
                return counter, "out_of_range"
            values[name] = v
        return counter, values

    def _decode_checked_generic(self, data: bytes | bytearray) -> tuple[int, dict | str]:
        """:meth:`decode_checked` by the per-signal rules (SignalSpec.from_raw / in_range)."""
        raw = self.decode_raw(data)
        values: dict = {}
        for sg in self.signals:
            v = sg.from_raw(raw[sg.name])
            if sg.physical and math.isnan(v):
                if sg.nullable:
                    values[sg.name] = v
                    continue
                return raw["Counter"], "non_finite"
            if not sg.in_range(v):
                return raw["Counter"], "out_of_range"
            values[sg.name] = v
        return raw["Counter"], values

    def _encode_generic(self, values: Mapping[str, float | int], counter: int) -> bytes:
        raw: dict[str, int] = {"Counter": counter & 0xF, "CRC": 0}
        for s in self.signals:
            try:
                v = values[s.name]
            except KeyError:
                raise EncodeError(f"{self.name}: missing signal {s.name}") from None
            raw[s.name] = s.to_raw(v)
        if self._bits is None:
            data = bytearray(self.message.encode(raw, scaling=False, padding=False, strict=False))
        else:
            word = 0
            for name, start, length, _signed in self._bits:
                word |= (raw[name] & ((1 << length) - 1)) << start
            data = bytearray(word.to_bytes(8, "little"))
        data[7] = frame_crc(self.frame_id, data)
        return bytes(data)

    def decode_raw(self, data: bytes | bytearray) -> dict[str, int]:
        """8 data bytes -> raw integers of all signals (Counter and CRC included)."""
        if self._bits is None:
            return self.message.decode(bytes(data), decode_choices=False, scaling=False)
        word = int.from_bytes(data, "little")
        out = {}
        for name, start, length, signed in self._bits:
            r = (word >> start) & ((1 << length) - 1)
            if signed and r >> (length - 1):
                r -= 1 << length
            out[name] = r
        return out


class GroupCodec:
    """Encoder/decoder of one frame group (``cmd``, ``nav`` or ``status``)."""

    def __init__(self, name: str, db=None) -> None:
        db = db if db is not None else load_database()
        self.name = name
        self.frames: tuple[FrameSpec, ...] = tuple(FrameSpec(db.get_message_by_name(n)) for n in GROUP_FRAMES[name])
        self.by_id: dict[int, FrameSpec] = {f.frame_id: f for f in self.frames}
        self.ids: tuple[int, ...] = tuple(f.frame_id for f in self.frames)
        self.signal_names: tuple[str, ...] = tuple(s.name for f in self.frames for s in f.signals)
        self.signals: dict[str, SignalSpec] = {s.name: s for f in self.frames for s in f.signals}
        if len(self.signals) != len(self.signal_names):
            raise ValueError(f"group {name}: signal names must be unique")
        self.filter_base, self.filter_mask = GROUP_FILTERS[name]

    def encode(self, values: Mapping[str, float | int], counter: int) -> list[tuple[int, bytes]]:
        """Encode one group sample: a list of (frame id, 8 bytes) in send order."""
        return [(f.frame_id, f.encode(values, counter)) for f in self.frames]

    def in_group_range(self, frame_id: int) -> bool:
        return (frame_id & self.filter_mask) == self.filter_base

    def can_filter(self) -> dict:
        """A python-can filter dict matching this group's identifier range."""
        return {"can_id": self.filter_base, "can_mask": self.filter_mask, "extended": False}


_DB = None


def load_database(path: str | Path | None = None):
    """The cantools database of the protocol (cached for the packaged DBC)."""
    global _DB
    if path is not None:
        return cantools.database.load_file(str(path))
    if _DB is None:
        _DB = cantools.database.load_file(str(DBC_PATH))
    return _DB


_CODECS: dict[str, GroupCodec] = {}


def codec(name: str) -> GroupCodec:
    """Shared :class:`GroupCodec` for ``name`` (codecs are immutable after construction)."""
    c = _CODECS.get(name)
    if c is None:
        c = _CODECS[name] = GroupCodec(name)
    return c


def nav_values(tick: int, time_of_validity_s: float, state, nav_status: int = NAV_ALL_VALID) -> dict:
    """Nav group values from (tick, time of validity [s], 10-state SI sequence)."""
    values = dict(zip(NAV_STATE_SIGNALS, (float(v) for v in state)))
    if len(values) != 10:
        raise EncodeError(f"state: expected 10 values, got {len(values)}")
    values["Tick"] = int(tick)
    values["TimeOfValidity"] = float(time_of_validity_s)
    values["NavStatus"] = int(nav_status)
    return values


def cmd_values(tick: int, thrusts, fins=(), flags: int = CMD_ENABLE) -> dict:
    """Cmd group values from (echoed tick, thrusts [N], fin angles [rad], flags); unused slots 0.

    Non-finite commands are refused (EncodeError): the autopilot never sends "not available"."""
    thrusts = [float(t) for t in thrusts]
    fins = [float(f) for f in fins]
    if not all(math.isfinite(v) for v in thrusts + fins):
        raise EncodeError(f"non-finite actuator command: thrusts {thrusts}, fins {fins}")
    if len(thrusts) > N_THRUST_SLOTS:
        raise EncodeError(f"at most {N_THRUST_SLOTS} thrusters on the bus, got {len(thrusts)}")
    if len(fins) > N_FIN_SLOTS:
        raise EncodeError(f"at most {N_FIN_SLOTS} fins on the bus, got {len(fins)}")
    values: dict = {"Tick": int(tick), "CmdFlags": int(flags)}
    for i in range(N_THRUST_SLOTS):
        values[f"Thrust{i}"] = thrusts[i] if i < len(thrusts) else 0.0
    for i in range(N_FIN_SLOTS):
        values[f"Fin{i}"] = fins[i] if i < len(fins) else 0.0
    return values
