"""MAVLink 2 signing: the key file, and the signing timestamps that outlive a restart.

The signing specification (mavlink.io, "Message Signing", Timestamp Handling) asks a system to
store its timestamp regularly and, at start, to use the larger of the stored one and the clock's.
pymavlink keeps, besides our own timestamp, the last timestamp accepted from each stream (link id,
system, component) and refuses anything not newer; a new stream is accepted up to one minute behind
our timestamp. Without the streams on disk a restart forgets them, and a packet captured in the
minute before it is accepted once more (a replay). So :class:`SigningTimestamps` stores both, in
``state_dir/signing.json``, at most every ``SAVE_PERIOD_S`` when they changed and at shutdown, and
restores them at start moved forward by ``SAVE_PERIOD_S`` worth of timestamp: what was accepted after
the last save (a crash) is then older than what we restore. A stream's first packet is a gap that
margin cannot close (before the save the stream is not on disk at all, and after a kill -9 its
packets were accepted again as a new stream: issue 20, defect 4), so a new stream is saved at once,
by the receive thread, before the packet that opened it is handled: nothing a stream causes
happens before the stream is on disk. Timestamps are in the specification's unit,
10 us since 2015-01-01 00:00 UTC.
"""

from __future__ import annotations

import hashlib
import os
import threading
import time
from pathlib import Path
from typing import Any

from autopilot.links.mavlink import storage

FILE_NAME = "signing.json"
SAVE_PERIOD_S = 2.0            # at most this much signing history is lost by a crash
TICKS_PER_S = 100_000          # timestamp unit: 10 us
EPOCH_2015_UNIX_S = 1420070400
MAX_STREAMS = 1024             # only holders of the key create streams; a bound all the same


def load_signing_key(path: str | os.PathLike) -> bytes:
    """A 32-byte key from a file: 32 raw bytes, 64 hex digits, or a passphrase (SHA-256 of it, as
    MAVProxy's ``signing setup PASSPHRASE``)."""
    raw = Path(path).read_bytes()
    text = raw.strip()
    if len(raw) == 32 and not all(32 <= b < 127 for b in raw):
        return raw
    try:
        s = text.decode("ascii")
        if len(s) == 64:
            return bytes.fromhex(s)
    except (UnicodeDecodeError, ValueError):
        pass
    if not text:
        raise ValueError(f"{path}: empty signing key file")
    return hashlib.sha256(text).digest()


def clock_timestamp(unix_s: float | None = None) -> int:
    """The signing timestamp the clock implies (10 us units since 2015-01-01 UTC)."""
    unix_s = time.time() if unix_s is None else unix_s
    return int(max(0.0, unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S)


def _parse(obj: Any) -> tuple[int, dict[tuple[int, int, int], int]]:
    timestamp = int(obj["timestamp"])
    streams = {}
    for key, value in obj["streams"].items():
        link, sysid, compid = (int(v) for v in key.split(","))
        streams[(link, sysid, compid)] = int(value)
    if timestamp < 0 or any(v < 0 for v in streams.values()):
        raise ValueError("negative timestamp")
    return timestamp, streams


class SigningTimestamps:
    """Persist and restore pymavlink's signing state (``mav.signing``) in ``state_dir``."""

    def __init__(self, state_dir: Path | str | None) -> None:
        self.path = Path(state_dir) / FILE_NAME if state_dir is not None else None
        self.problem: storage.CorruptStateFile | None = None
        self._saved: tuple | None = None
        self._last_save = 0.0
        self._streams_seen = 0  # streams pymavlink knew at the last save (a new one is saved at once)
        self._lock = threading.Lock()  # the receive thread (a new stream) and the timer thread save

    def restore(self, signing) -> None:
        """Move ``signing`` (pymavlink's MAVLinkSigning, set up with the key) forward to what is stored:
        our timestamp = max(clock, stored + SAVE_PERIOD_S), each stream's = stored + SAVE_PERIOD_S."""
        ahead = int(SAVE_PERIOD_S * TICKS_PER_S)
        stored_ts, streams = 0, {}
        if self.path is not None:
            try:
                loaded = storage.load_checked(self.path, _parse)
            except storage.CorruptStateFile as e:
                self.problem = e  # the caller reports it; we start from the clock
                loaded = None
            if loaded is not None:
                stored_ts, streams = loaded
                stored_ts += ahead
        signing.timestamp = max(int(signing.timestamp), clock_timestamp(), stored_ts)
        for key, value in streams.items():
            signing.stream_timestamps[key] = max(signing.stream_timestamps.get(key, 0), value + ahead)

    def save_if_due(self, signing, now_s: float | None = None, force: bool = False) -> bool:
        """Write the state when it changed and SAVE_PERIOD_S has passed (or ``force``, at shutdown).
        Returns True when it wrote."""
        if self.path is None:
            return False
        with self._lock:
            return self._save(signing, time.monotonic() if now_s is None else now_s, force)

    def has_new_stream(self, signing) -> bool:
        """pymavlink accepted a stream not yet on disk (one comparison: called for every packet)."""
        return len(signing.stream_timestamps) != self._streams_seen

    def _save(self, signing, now_s: float, force: bool) -> bool:
        if not force and now_s - self._last_save < SAVE_PERIOD_S:
            return False
        streams = dict(signing.stream_timestamps)  # a copy: the receive thread adds to it
        self._streams_seen = len(streams)
        if len(streams) > MAX_STREAMS:  # keep the newest
            streams = dict(sorted(streams.items(), key=lambda kv: kv[1])[-MAX_STREAMS:])
        state = (int(signing.timestamp), tuple(sorted(streams.items())))
        self._last_save = now_s
        if state == self._saved:
            return False
        storage.write_json(self.path, {"timestamp": state[0],
                                       "streams": {f"{k[0]},{k[1]},{k[2]}": v for k, v in state[1]}})
        self._saved = state
        return True
