"""DroneCAN (UAVCAN v0) wire format on classic CAN: bit packing, transfer CRC, framing, reassembly.

No clock is read and no bus is touched here: :func:`transfer_frames` turns a payload into
``(can_id, data)`` frames, :class:`Reassembler` turns received frames back into transfers.

Bit packing (DSDL): fields back to back, no alignment, written most significant bit first; a field
of ``n`` bits is split into its little-endian bytes, each full byte written as 8 bits, the last
partial byte as its ``n mod 8`` low bits. Dynamic arrays carry a length prefix except a top-level
last array of elements of 8 bits or more (tail array optimisation): its length is what remains.

Framing: a payload of up to 7 bytes goes in one frame; longer ones are prefixed with the transfer
CRC (CRC-16-CCITT, initial value 0xFFFF, seeded with the data type's 64-bit signature as 8
little-endian bytes), little-endian, and cut into 7-byte pieces. Every frame ends with the tail
byte: start (bit 7), end (bit 6), toggle (bit 5, 0 in the first frame), transfer ID (bits 4-0).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

MAX_TRANSFER_ID = 31
SOT, EOT, TOGGLE = 0x80, 0x40, 0x20
#: how long a multi-frame transfer may take to complete before it is dropped [s] (libcanard: 2 s)
TRANSFER_TIMEOUT_S = 2.0
FLOAT16_MAX = 65504.0


# --- CRC ---------------------------------------------------------------------------------------------
def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16-CCITT (poly 0x1021, no reflection, no final XOR) of ``data`` from ``crc``."""
    t = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ b]
    return crc


def transfer_crc(signature: int, payload: bytes) -> int:
    """The multi-frame transfer CRC: over the data type signature (8 bytes LE), then the payload."""
    return crc16(payload, crc16(signature.to_bytes(8, "little")))


# --- bit packing -------------------------------------------------------------------------------------
def _reorder(value: int, bits: int) -> int:
    """An unsigned ``bits``-wide value in DSDL stream order (little-endian bytes, MSB-first bits)."""
    out = 0
    while bits > 0:
        n = 8 if bits >= 8 else bits
        out = (out << n) | (value & ((1 << n) - 1))
        value >>= 8
        bits -= n
    return out


def _unorder(chunk: int, bits: int) -> int:
    """Inverse of :func:`_reorder`."""
    value, shift, left = 0, 0, bits
    while left > 0:
        n = 8 if left >= 8 else left
        left -= n
        value |= ((chunk >> left) & ((1 << n) - 1)) << shift
        shift += 8
    return value


class BitWriter:
    """Appends DSDL fields to a bit stream held in one Python integer."""

    __slots__ = ("acc", "nbits")

    def __init__(self) -> None:
        self.acc = 0
        self.nbits = 0

    def uint(self, value: int, bits: int) -> "BitWriter":
        """An unsigned field, saturated into its range (DSDL's default cast mode)."""
        value = 0 if value < 0 else min(int(value), (1 << bits) - 1)
        self.acc = (self.acc << bits) | _reorder(value, bits)
        self.nbits += bits
        return self

    def int(self, value: int, bits: int) -> "BitWriter":
        """A signed (two's complement) field, saturated into its range."""
        lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
        value = lo if value < lo else (hi if value > hi else int(value))
        self.acc = (self.acc << bits) | _reorder(value & ((1 << bits) - 1), bits)
        self.nbits += bits
        return self

    def float16(self, value: float) -> "BitWriter":
        """An IEEE half; finite values beyond its range saturate; NaN is 0x7FFF (as pydronecan and
        libcanard write it)."""
        if math.isnan(value):
            return self.uint(0x7FFF, 16)
        if math.isfinite(value):
            value = max(-FLOAT16_MAX, min(FLOAT16_MAX, value))
        return self.uint(struct.unpack("<H", struct.pack("<e", value))[0], 16)

    def void(self, bits: int) -> "BitWriter":
        return self.uint(0, bits)

    def raw(self, data: bytes) -> "BitWriter":
        for b in data:
            self.uint(b, 8)
        return self

    def payload(self) -> bytes:
        """The stream, zero-padded to whole bytes."""
        pad = -self.nbits % 8
        n = (self.nbits + pad) // 8
        return (self.acc << pad).to_bytes(n, "big") if n else b""


class DecodeError(ValueError):
    """A payload that does not hold the message it should (too short)."""


class BitReader:
    """Reads DSDL fields from a payload."""

    __slots__ = ("acc", "left")

    def __init__(self, payload: bytes) -> None:
        self.acc = int.from_bytes(payload, "big")
        self.left = 8 * len(payload)

    def _take(self, bits: int) -> int:
        if bits > self.left:
            raise DecodeError(f"payload too short: {bits} bits wanted, {self.left} left")
        self.left -= bits
        return (self.acc >> self.left) & ((1 << bits) - 1)

    def uint(self, bits: int) -> int:
        return _unorder(self._take(bits), bits)

    def int(self, bits: int) -> int:
        v = self.uint(bits)
        return v - (1 << bits) if v >> (bits - 1) else v

    def float16(self) -> float:
        return struct.unpack("<e", struct.pack("<H", self.uint(16)))[0]

    def void(self, bits: int) -> None:
        self._take(bits)

    def raw(self, n: int) -> bytes:
        return bytes(self.uint(8) for _ in range(n))


# --- identifiers -------------------------------------------------------------------------------------
def message_id(priority: int, dtid: int, source: int) -> int:
    """29-bit identifier of a message transfer."""
    return ((priority & 0x1F) << 24) | ((dtid & 0xFFFF) << 8) | (source & 0x7F)


def service_id(priority: int, dtid: int, request: bool, destination: int, source: int) -> int:
    """29-bit identifier of a service transfer (bit 7 set)."""
    return ((priority & 0x1F) << 24) | ((dtid & 0xFF) << 16) | (int(request) << 15) | \
        ((destination & 0x7F) << 8) | 0x80 | (source & 0x7F)


@dataclass(frozen=True)
class TransferId:
    """What a 29-bit identifier says: priority, data type, source, and for services the direction."""

    priority: int
    dtid: int
    source: int
    service: bool
    request: bool = False
    destination: int = 0

    @classmethod
    def parse(cls, can_id: int) -> "TransferId":
        prio, src = (can_id >> 24) & 0x1F, can_id & 0x7F
        if can_id & 0x80:
            return cls(prio, (can_id >> 16) & 0xFF, src, True, bool(can_id & 0x8000), (can_id >> 8) & 0x7F)
        if src == 0:  # anonymous: the low 2 bits of the DTID only
            return cls(prio, (can_id >> 8) & 0x3, 0, False)
        return cls(prio, (can_id >> 8) & 0xFFFF, src, False)


# --- framing -----------------------------------------------------------------------------------------
def transfer_frames(can_id: int, payload: bytes, transfer_id: int, signature: int) -> list[tuple[int, bytes]]:
    """The classic-CAN frames ``(can_id, data)`` of one transfer."""
    tid = transfer_id & MAX_TRANSFER_ID
    if len(payload) <= 7:
        return [(can_id, payload + bytes((SOT | EOT | tid,)))]
    data = transfer_crc(signature, payload).to_bytes(2, "little") + payload
    frames = []
    toggle = 0
    for i in range(0, len(data), 7):
        tail = tid | toggle | (SOT if i == 0 else 0) | (EOT if i + 7 >= len(data) else 0)
        frames.append((can_id, data[i:i + 7] + bytes((tail,))))
        toggle ^= TOGGLE
    return frames


#: reasons a received DroneCAN frame or transfer is rejected (:class:`Reassembler.rejected`)
DC_REJECT_REASONS = ("empty_frame", "unknown_type", "no_start", "bad_toggle", "bad_transfer_id", "bad_crc",
                     "incomplete", "timeout", "decode_error")


@dataclass
class _Partial:
    tid: int
    toggle: int
    started_s: float
    data: bytearray = field(default_factory=bytearray)


class Reassembler:
    """Rebuilds transfers from frames. ``feed`` returns ``(TransferId, payload)`` when one completes;
    every frame or transfer it drops is counted under one reason of :data:`DC_REJECT_REASONS` in
    :attr:`rejected` (``no_start``: a middle frame with no transfer begun; ``incomplete``: a transfer
    abandoned because the next one started; ``timeout``: one older than :data:`TRANSFER_TIMEOUT_S`).

    ``signatures`` maps ``(dtid, is_service)`` to the signature of each type this node takes in;
    frames of other types are counted as ``unknown_type`` and dropped (a multi-frame transfer
    cannot be checked without its signature). Standard (11-bit) frames are not DroneCAN: the caller
    passes extended frames only."""

    def __init__(self, signatures: dict[tuple[int, bool], int]) -> None:
        self.signatures = dict(signatures)
        self._partial: dict[int, _Partial] = {}
        self.rejected = dict.fromkeys(DC_REJECT_REASONS, 0)
        self.transfers = 0

    def feed(self, can_id: int, data: bytes, now_s: float) -> tuple[TransferId, bytes] | None:
        if not data:
            self.rejected["empty_frame"] += 1
            return None
        tail = data[-1]
        tid, sot, eot, toggle = tail & MAX_TRANSFER_ID, tail & SOT, tail & EOT, tail & TOGGLE
        meta = TransferId.parse(can_id)
        signature = self.signatures.get((meta.dtid, meta.service))
        if signature is None:
            self.rejected["unknown_type"] += 1
            return None
        if sot and eot:
            self._partial.pop(can_id, None)
            self.transfers += 1
            return meta, bytes(data[:-1])
        part = self._partial.get(can_id)
        if part is not None and now_s - part.started_s > TRANSFER_TIMEOUT_S:
            self.rejected["timeout"] += 1
            del self._partial[can_id]
            part = None
        if sot:
            if part is not None:  # a new transfer starts before the last one ended: that one is lost
                self.rejected["incomplete"] += 1
            if toggle:
                self.rejected["bad_toggle"] += 1
                self._partial.pop(can_id, None)
                return None
            self._partial[can_id] = _Partial(tid, TOGGLE, now_s, bytearray(data[:-1]))
            return None
        if part is None:
            self.rejected["no_start"] += 1
            return None
        if tid != part.tid:
            self.rejected["bad_transfer_id"] += 1
            del self._partial[can_id]
            return None
        if toggle != part.toggle:
            self.rejected["bad_toggle"] += 1
            del self._partial[can_id]
            return None
        part.data += data[:-1]
        part.toggle ^= TOGGLE
        if not eot:
            return None
        del self._partial[can_id]
        body = bytes(part.data)
        if len(body) < 3 or int.from_bytes(body[:2], "little") != transfer_crc(signature, body[2:]):
            self.rejected["bad_crc"] += 1
            return None
        self.transfers += 1
        return meta, body[2:]
