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
    """Writes frames to ``path`` (format from its suffix). ``log_rx``/``log_tx``, then ``close``."""

    def __init__(self, path: str | Path, channel: str = "can0") -> None:
        self.path = Path(path)
        if self.path.suffix not in FORMATS:
            raise ValueError(f"bus log {self.path}: suffix must be one of {', '.join(FORMATS)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.channel = _loggable_channel(channel)
        self._writer = can.Logger(str(self.path))
        self.count = 0

    def log_rx(self, msg: can.Message) -> None:
        # SocketCAN flags frames from other sockets of the same host as locally routed
        # (python-can: is_rx False); for this node's log they are received frames
        msg.is_rx = True
        if not msg.timestamp:
            msg.timestamp = time.time()
        msg.channel = self.channel  # one log, one bus: its own name (BLF needs a small number)
        self._writer.on_message_received(msg)
        self.count += 1

    def log_tx(self, msg: can.Message) -> None:
        copy = can.Message(timestamp=time.time(), arbitration_id=msg.arbitration_id,
                           is_extended_id=msg.is_extended_id, data=msg.data, dlc=msg.dlc,
                           is_rx=False, channel=self.channel, is_fd=msg.is_fd)
        self._writer.on_message_received(copy)
        self.count += 1

    def close(self) -> None:
        self._writer.stop()

    def __enter__(self) -> "BusLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
