"""Validation and reassembly of received frame groups.

:class:`GroupReceiver` takes received frames one at a time (``feed``) and returns a group's
physical values when, and only when, a complete and valid group has arrived. Everything else is
rejected and counted in :class:`RxStats` under one reason:

``bad_length``        DLC is not 8 (or the frame is remote / error / extended / FD)
``unknown_id``        identifier inside the group's range but not defined in the DBC
``bad_checksum``      CRC byte does not match (identifier + bytes 0-6)
``non_finite``        a scaled signal carries the not-available sentinel (NaN), except in the
                      signals of :data:`~autopilot.links.can.protocol.NULLABLE_SIGNALS`
``out_of_range``      a value outside the DBC's [min, max]
``repeated_counter``  a frame whose counter is that of the group finished last, or whose
                      identifier already arrived under the current group's counter
``skipped_counter``   a complete group whose counter is not last + 1 (mod 16), i.e. at least one
                      whole group was lost; the receiver re-synchronises on it, so the next
                      consecutive group is accepted
``incomplete_group``  a partial group abandoned: frames with another counter arrived first,
                      or one of its identifiers repeated

One counter value identifies one group: a group is *finished* when it completes (accepted or
not) or is abandoned, and its counter becomes the reference for the next one. A sender
advances the counter for every group, also after a fault: a group with one bad frame costs that
group only (it is abandoned when the next one starts, and the next one follows on). Frames
rejected for a per-frame reason (length, checksum, value) are dropped, so their group also
counts as ``incomplete_group``. The first complete group after construction (or ``reset()``)
is accepted without a continuity check. Re-using a counter for a new group violates the
protocol; it is caught whenever the new group repeats an identifier already received under that
counter (a 4-bit counter cannot catch every such violation). No clocks are read here.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from .protocol import FRAME_LEN, GroupCodec, frame_crc

REJECT_REASONS: tuple[str, ...] = (
    "bad_length", "unknown_id", "bad_checksum", "non_finite", "out_of_range",
    "repeated_counter", "skipped_counter", "incomplete_group",
)


@dataclass
class RxStats:
    """Receive counters. ``rejected`` is the sum over the reasons in :data:`REJECT_REASONS`."""

    frames: int = 0  #: frames seen in the group's identifier range
    frames_accepted: int = 0  #: frames that passed the per-frame checks
    groups: int = 0  #: complete, valid groups delivered
    bad_length: int = 0
    unknown_id: int = 0
    bad_checksum: int = 0
    non_finite: int = 0
    out_of_range: int = 0
    repeated_counter: int = 0
    skipped_counter: int = 0
    incomplete_group: int = 0
    ignored: int = 0  #: frames outside the group's range (other traffic that passed the filter)
    overflow_polls: int = 0  #: polls that stopped at the per-poll frame limit
    tx_errors: int = 0  #: groups the bus refused to send (link side)
    bus_errors: int = 0  #: receive calls the bus failed (e.g. the socketcand server went away)

    @property
    def rejected(self) -> int:
        return sum(getattr(self, r) for r in REJECT_REASONS)

    def as_dict(self) -> dict[str, int]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["rejected"] = self.rejected
        return d


class GroupReceiver:
    """Reassembles and validates one group; see the module docstring for the rules."""

    def __init__(self, codec: GroupCodec, stats: RxStats | None = None) -> None:
        self.codec = codec
        self.stats = stats if stats is not None else RxStats()
        self._n = len(codec.frames)
        self.reset()

    def reset(self) -> None:
        self._pending_counter: int | None = None  #: counter of the group being assembled
        self._pending: dict[int, dict] = {}  #: its valid frames' values by identifier
        self._seen: set[int] = set()  #: its identifiers seen (valid or not)
        self._last_counter: int | None = None  #: counter of the group finished last

    def _abandon(self) -> None:
        self._reject("incomplete_group")
        self._last_counter = self._pending_counter
        self._pending = {}
        self._seen = set()
        self._pending_counter = None

    def _reject(self, reason: str) -> None:
        setattr(self.stats, reason, getattr(self.stats, reason) + 1)

    def feed(self, frame_id: int, data: bytes | bytearray, *, is_extended: bool = False,
             is_remote: bool = False, is_error: bool = False, is_fd: bool = False) -> dict | None:
        """Feed one received frame; returns the group's values when it completes validly."""
        if is_error or not self.codec.in_group_range(frame_id) or is_extended:
            self.stats.ignored += 1
            return None
        st = self.stats
        st.frames += 1
        spec = self.codec.by_id.get(frame_id)
        if spec is None:
            self._reject("unknown_id")
            return None
        if is_remote or is_fd or len(data) != FRAME_LEN:
            self._reject("bad_length")
            return None
        if frame_crc(frame_id, data) != data[7]:
            self._reject("bad_checksum")
            return None
        counter, decoded = spec.decode_checked(data)
        # -- group bookkeeping: one counter value identifies one group --------------------------
        if counter != self._pending_counter:
            if self._pending_counter is not None:
                self._abandon()
            if counter == self._last_counter:
                self._reject("repeated_counter")
                return None
            self._pending_counter = counter
        elif frame_id in self._seen:
            # an identifier twice under one counter: the group is abandoned, the frame repeated
            self._abandon()
            self._reject("repeated_counter")
            return None
        self._seen.add(frame_id)
        # -- values (checked while decoding: non_finite, out_of_range) -------------------------------
        if isinstance(decoded, str):
            self._reject(decoded)
            return None
        values = decoded
        st.frames_accepted += 1
        self._pending[frame_id] = values
        if len(self._pending) < self._n:
            return None
        merged: dict = {}
        for part in self._pending.values():
            merged.update(part)
        last = self._last_counter
        self._last_counter = counter
        self._pending = {}
        self._seen = set()
        self._pending_counter = None
        if last is not None and counter != (last + 1) & 0xF:
            self._reject("skipped_counter")
            return None
        st.groups += 1
        merged["_counter"] = counter
        return merged
