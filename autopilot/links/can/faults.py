"""Fault injection for tests: real, deliberately broken frames to put on a real bus.

Each helper takes a group's frames (``CanNavPublisher.nav_frames(...)`` or
``GroupSender.frames(...)``) and returns a new list; nothing is mocked, the result is sent with
``CanNavPublisher.send_frames`` (or ``bus.send``) and must be caught by the receiver's
validation (:mod:`autopilot.links.can.validation`):

==========================  ==========================  ============================
helper                      fault                       expected rejection
==========================  ==========================  ============================
``corrupt_checksum``        one bit of a data byte      ``bad_checksum``
``wrong_length``            DLC 7 (truncated)           ``bad_length``
``unknown_id_frame``        undefined id in the range   ``unknown_id``
``with_counter``            counter rewritten, CRC ok   ``repeated_`` / ``skipped_counter``
``drop_frame``              one frame missing           ``incomplete_group``
``set_raw``                 any raw value, CRC ok       ``out_of_range`` / ``non_finite``
==========================  ==========================  ============================
"""

from __future__ import annotations

from typing import Sequence

import can

from .protocol import codec, frame_crc

_ALL = {}


def _spec(frame_id: int):
    if not _ALL:
        for g in ("nav", "cmd", "status"):
            _ALL.update(codec(g).by_id)
    return _ALL[frame_id]


def _copy(m: can.Message, data: bytes | None = None, **kw) -> can.Message:
    d = bytes(m.data) if data is None else data
    args = dict(arbitration_id=m.arbitration_id, data=d, is_extended_id=m.is_extended_id, dlc=len(d))
    args.update(kw)
    return can.Message(**args)


def corrupt_checksum(frames: Sequence[can.Message], index: int = 0, byte: int = 0) -> list[can.Message]:
    """Flip the lowest bit of data byte ``byte`` of frame ``index`` (CRC left as it was)."""
    out = [_copy(m) for m in frames]
    d = bytearray(out[index].data)
    d[byte] ^= 0x01
    out[index] = _copy(out[index], bytes(d))
    return out


def wrong_length(frames: Sequence[can.Message], index: int = 0, length: int = 7) -> list[can.Message]:
    """Frame ``index`` truncated (or zero-padded) to ``length`` bytes."""
    out = [_copy(m) for m in frames]
    d = bytes(out[index].data)[:length].ljust(length, b"\0")
    out[index] = _copy(out[index], d)
    return out


def unknown_id_frame(frame_id: int = 0x10F) -> can.Message:
    """A well-formed 8-byte frame (valid-looking CRC) on an undefined id of the nav range."""
    d = bytearray(8)
    d[7] = frame_crc(frame_id, d)
    return can.Message(arbitration_id=frame_id, data=bytes(d), is_extended_id=False)


def set_raw(frame: can.Message, signal: str, raw: int, fix_crc: bool = True) -> can.Message:
    """Rewrite one signal's raw value (and the CRC, so only the value check can catch it)."""
    spec = _spec(frame.arbitration_id)
    values = spec.decode_raw(bytes(frame.data))
    values[signal] = raw
    d = bytearray(spec.message.encode(values, scaling=False, padding=False, strict=False))
    if fix_crc:
        d[7] = frame_crc(frame.arbitration_id, d)
    return _copy(frame, bytes(d))


def with_counter(frames: Sequence[can.Message], counter: int) -> list[can.Message]:
    """All frames re-stamped with rolling ``counter`` (CRC recomputed)."""
    return [set_raw(m, "Counter", counter & 0xF) for m in frames]


def set_value(frames: Sequence[can.Message], signal: str, raw: int) -> list[can.Message]:
    """The frame carrying ``signal`` gets ``raw`` (CRC fixed); the other frames unchanged."""
    out = []
    for m in frames:
        spec = _spec(m.arbitration_id)
        out.append(set_raw(m, signal, raw) if any(s.name == signal for s in spec.signals) else _copy(m))
    return out


def non_finite(frames: Sequence[can.Message], signal: str = "X") -> list[can.Message]:
    """``signal`` set to its not-available sentinel (decodes as NaN)."""
    spec = next(s for m in frames for s in _spec(m.arbitration_id).signals if s.name == signal)
    return set_value(frames, signal, spec.sentinel)


def out_of_range(frames: Sequence[can.Message], signal: str = "U") -> list[can.Message]:
    """``signal`` set to a raw value inside its bit field but above the DBC maximum."""
    spec = next(s for m in frames for s in _spec(m.arbitration_id).signals if s.name == signal)
    raw = spec.raw_max if spec.sentinel != spec.raw_max else spec.raw_max - 1
    if raw * spec.scale + spec.offset <= spec.maximum:
        raise ValueError(f"{signal}: its whole raw range is valid")
    return set_value(frames, signal, raw)


def drop_frame(frames: Sequence[can.Message], index: int = -1) -> list[can.Message]:
    """The group without frame ``index``."""
    out = [_copy(m) for m in frames]
    del out[index]
    return out
