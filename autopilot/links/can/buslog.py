"""Bus logging in standard formats, for every run (daemon and simulator).

:class:`BusLogger` writes every frame it is given, received and transmitted, through
python-can's writers, chosen by the file suffix: ``.log`` (candump -L format, readable by
``can-utils``' ``canplayer``/``log2asc`` and by :class:`can.LogReader`), ``.asc`` (Vector ASCII)
or ``.blf`` (Vector binary). Timestamps are wall-clock seconds (for humans and tools; nothing
control-relevant reads them). Use :func:`run_log_path` to name a run's file.

A ``.log`` capture decodes with the protocol's DBC by any cantools install::

    python -m cantools decode --single-line autopilot/links/can/auv.dbc < run/can.log
"""

from __future__ import annotations

import time
from pathlib import Path

import can

FORMATS = (".log", ".asc", ".blf")
_CAN_ERR_ID = 0x20000080  # CAN_ERR_FLAG | CAN_ERR_BUSERROR, as python-can's candump writer logs an error frame


def run_log_path(run_dir: str | Path, stem: str = "can", fmt: str = "log") -> Path:
    """``<run_dir>/<stem>.<fmt>`` (the directory is created)."""
    fmt = fmt.lstrip(".")
    if "." + fmt not in FORMATS:
        raise ValueError(f"bus log format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    return run_dir / f"{stem}.{fmt}"


def _loggable_channel(channel: str) -> str:
    """The channel name as logged: itself if every format can carry it, else ``can0``.

    candump and ASC take a name, BLF a 16-bit number python-can derives from the name's digits, so
    a name like a virtual bus's random id (``c-7051ea6...``) is logged as ``can0``."""
    from can.util import channel2int

    n = channel2int(channel)
    if not channel or any(ch.isspace() for ch in str(channel)) or n is None or not 0 <= n < 65535:
        return "can0"
    return str(channel)


class BusLogger:
    """Writes frames to ``path`` (format from its suffix). ``log_rx``/``log_tx``, then ``close``.

    ``log_rx_frames`` / ``log_tx_frames`` take the plain tuples of the batch path
    (:mod:`autopilot.links.can.socketcand`) and stamp them with this host's wall clock; for
    ``.log`` they write the candump line directly (the same line python-can's writer produces,
    without a ``can.Message`` per frame)."""

    def __init__(self, path: str | Path, channel: str = "can0") -> None:
        self.path = Path(path)
        if self.path.suffix not in FORMATS:
            raise ValueError(f"bus log {self.path}: suffix must be one of {', '.join(FORMATS)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.channel = _loggable_channel(channel)
        self._writer = can.Logger(str(self.path))
        self._candump = self._writer.file if isinstance(self._writer, can.CanutilsLogWriter) else None
        self._last_ts = 0.0
        self.count = 0

    def log_rx(self, msg: can.Message) -> None:
        if self._candump is not None and not (msg.is_remote_frame or msg.is_fd):
            self._log_frames([(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_error_frame)], True)
            return
        # SocketCAN flags frames from other sockets of the same host as locally routed
        # (python-can: is_rx False); for this node's log they are received frames
        msg.is_rx = True
        if not msg.timestamp:
            msg.timestamp = time.time()
        msg.channel = self.channel  # one log, one bus: its own name (BLF needs a small number)
        self._writer.on_message_received(msg)
        self.count += 1

    def log_tx(self, msg: can.Message) -> None:
        if self._candump is not None and not (msg.is_remote_frame or msg.is_fd):
            self._log_frames([(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_error_frame)], False)
            return
        copy = can.Message(timestamp=time.time(), arbitration_id=msg.arbitration_id,
                           is_extended_id=msg.is_extended_id, data=msg.data, dlc=msg.dlc,
                           is_rx=False, channel=self.channel, is_fd=msg.is_fd)
        self._writer.on_message_received(copy)
        self.count += 1

    def log_rx_frames(self, frames) -> None:
        """Received ``(id, data, is_extended, is_error, timestamp)`` tuples."""
        self._log_frames(((f[0], f[1], f[2], f[3]) for f in frames), True)

    def log_tx_frames(self, frames, extended: bool = False) -> None:
        """Transmitted ``(id, data)`` pairs (standard identifiers, or 29-bit ones with ``extended``)."""
        self._log_frames(((fid, data, extended, False) for fid, data in frames), False)

    def _log_frames(self, frames, rx: bool) -> None:
        ts = max(time.time(), self._last_ts)  # candump logs are non-decreasing in time
        self._last_ts = ts
        if self._candump is None:
            for fid, data, ext, err in frames:
                self._writer.on_message_received(can.Message(
                    timestamp=ts, arbitration_id=fid, data=data, is_extended_id=ext, is_error_frame=err,
                    is_rx=rx, channel=self.channel))
                self.count += 1
            return
        channel = f"can{self.channel}" if self.channel.isdigit() else self.channel  # as python-can's writer
        head = "(%f) %s " % (ts, channel)
        eol = " R\n" if rx else " T\n"
        lines = []
        for fid, data, ext, err in frames:
            if err:
                lines.append(f"{head}{_CAN_ERR_ID:08X}#{data.hex().upper()}\n")
            elif ext:
                lines.append(f"{head}{fid:08X}#{data.hex().upper()}{eol}")
            else:
                lines.append(f"{head}{fid:03X}#{data.hex().upper()}{eol}")
        self._candump.write("".join(lines))
        self.count += len(lines)

    def close(self) -> None:
        self._writer.stop()

    def __enter__(self) -> "BusLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
