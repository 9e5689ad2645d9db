"""A socketcand raw-mode client as a python-can bus, with a batch path for frame groups.

:class:`SocketcandBus` is a :class:`can.BusABC`: ``send``, ``recv``, filters, ``can.Notifier``
and python-can's loggers work on it as on any bus. It speaks the same protocol as python-can's
own ``socketcand`` interface (and connects to the same servers: a real ``socketcand`` serving a
SocketCAN ``can0``, or :mod:`autopilot.links.can.hub`); :func:`~autopilot.links.can.bus.open_bus`
uses it for ``interface: socketcand``. Why a second client: the protocol's frame groups are its
unit of work (7 nav frames, 4 command frames per control tick), and the stock client spends about
0.1 ms a group on per-frame text handling (a ``str`` receive buffer re-sliced per frame, a
``can.Message`` and a debug log record per frame, one ``select`` per ``recv``). Here:

* ``send_frames([(id, data), ...])`` writes a whole group in one ``send`` call;
* ``recv_frames(timeout)`` returns every complete frame received so far as plain tuples
  ``(arbitration_id, data, is_extended_id, is_error_frame, timestamp)``, filtered by the bus
  filters, without building ``can.Message`` objects;
* the receive buffer is ``bytes``, split on ``>`` once per read.

Never blocks longer than asked: the socket is non-blocking; ``recv(0)`` / ``recv_frames(0)`` is
one ``recv`` system call. ``send`` queues what the kernel does not take (at most
:data:`MAX_TX_BUFFER` bytes; beyond that :class:`can.CanOperationError`, like a full transmit
queue) and flushes it on the next call. A server that closes the connection raises
:class:`can.CanOperationError` from ``recv``/``send``. A line that is not a frame (``< error ... >``
from socketcand is an error frame; anything else is malformed) is counted in
:attr:`SocketcandBus.malformed` and skipped; bytes before a line's ``<`` are garbage (counted) and
the line after them is read; a line longer than :data:`MAX_LINE` bytes without an end marker
drops the buffer (counted). Timestamps are the server's (wall clock, for logs only). Like
python-can's socket buses, one bus is for one thread at a time.
"""

from __future__ import annotations

import select
import socket
import time
from collections import deque
from typing import Iterable

import can

#: Bytes queued for sending when the kernel's buffer is full, before ``send`` refuses frames.
MAX_TX_BUFFER = 256 * 1024
#: Longest line accepted without its ``>`` (a frame line is about 50 bytes).
MAX_LINE = 4096
CONNECT_TIMEOUT_S = 10.0

#: One received frame: (arbitration_id, data, is_extended_id, is_error_frame, timestamp [s]).
RxFrame = tuple


def _encode_send(can_id: int, data: bytes | bytearray, extended: bool) -> bytes:
    ident = b"%08X" % (can_id & 0x1FFFFFFF) if extended else b"%03X" % (can_id & 0x7FF)
    if not data:
        return b"< send %s 0 >" % ident
    return b"< send %s %d %s >" % (ident, len(data), bytes(data).hex(" ").encode())


def _parse_line(line: bytes):
    """One ``< ... >`` line (without ``>``) -> an RxFrame, None (control reply), or raise ValueError."""
    parts = line.split()
    if len(parts) < 2 or parts[0] != b"<":
        raise ValueError("not a socketcand line")
    kind = parts[1]
    if kind == b"frame":
        ident = parts[2]
        data = bytes.fromhex(parts[4].decode()) if len(parts) > 4 else b""
        if len(parts) > 5 or len(data) > 64:
            raise ValueError("bad frame data")
        return (int(ident, 16), data, len(ident) != 3, False, float(parts[3]))
    if kind == b"error":
        # socketcand reports a bus error without details: an error frame with one zero byte,
        # as python-can's own client does
        ident = int(parts[2], 16) & 0x1FFFFFFF if len(parts) > 2 else 0
        ts = float(parts[3]) if len(parts) > 3 else time.time()
        return (ident, b"\x00", True, True, ts)
    if kind in (b"ok", b"echo", b"hi"):
        return None
    raise ValueError(f"unknown socketcand reply {kind!r}")


def frame_to_message(frame: RxFrame, channel: str | None) -> can.Message:
    """An RxFrame as a received ``can.Message`` (the generic python-can ``recv`` path)."""
    can_id, data, ext, err, ts = frame
    return can.Message(timestamp=ts, arbitration_id=can_id, data=data, is_extended_id=ext, is_error_frame=err,
                       is_rx=True, channel=channel)


def compile_filters(filters) -> list[tuple[int, int, bool | None]] | None:
    """python-can filter dicts as ``(can_id, can_mask, extended or None)``; None: accept all."""
    return None if not filters else [(int(f["can_id"]), int(f["can_mask"]), f.get("extended")) for f in filters]


def filters_accept(compiled, can_id: int, extended: bool) -> bool:
    """python-can's rule: no filters, or any filter whose masked id (and ``extended``) match."""
    if compiled is None:
        return True
    for fid, mask, ext in compiled:
        if (ext is None or ext == extended) and (can_id & mask) == (fid & mask):
            return True
    return False


class SocketcandBus(can.BusABC):
    """python-can bus over a socketcand server in raw mode (see module docstring).

    ``SocketcandBus(channel="vcan0", host="127.0.0.1", port=29536, can_filters=None,
    tcp_tune=True)``: connects (retrying for up to ``connect_timeout_s``), opens ``channel`` and
    enters raw mode; raises :class:`can.CanInitializationError` when the server refuses."""

    def __init__(self, channel: str = "vcan0", host: str = "127.0.0.1", port: int = 29536,
                 can_filters=None, tcp_tune: bool = True, connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 **kwargs) -> None:
        self.channel = channel
        self.channel_info = f"socketcand on {channel}@{host}:{port}"
        self.malformed = 0  #: lines received that were neither a frame nor a known reply
        self._rx = b""
        self._tx = bytearray()
        self._frames: deque = deque()
        self._filter_list: list[tuple[int, int, bool | None]] | None = None
        self._sock = self._connect(host, int(port), connect_timeout_s)
        if tcp_tune:
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            self._handshake(channel, connect_timeout_s)
        except Exception:
            self._sock.close()
            raise
        self._sock.setblocking(False)
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    # -- connection ------------------------------------------------------------------------------
    @staticmethod
    def _connect(host: str, port: int, timeout_s: float) -> socket.socket:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                return socket.create_connection((host, port), timeout=max(deadline - time.monotonic(), 0.1))
            except OSError as exc:
                if time.monotonic() >= deadline:
                    raise can.CanInitializationError(f"socketcand {host}:{port}: {exc}") from exc
                time.sleep(0.05)

    def _expect(self, reply: bytes, deadline: float) -> None:
        """Read one ``< ... >`` line (blocking, until ``deadline``) and check it is ``reply``;
        bytes after it stay in the receive buffer (frames may follow at once)."""
        while b">" not in self._rx:
            self._sock.settimeout(max(deadline - time.monotonic(), 0.001))
            try:
                chunk = self._sock.recv(4096)
            except socket.timeout:
                raise can.CanInitializationError(f"socketcand: no {reply!r} from the server") from None
            if not chunk:
                raise can.CanInitializationError("socketcand: the server closed the connection")
            self._rx += chunk
        end = self._rx.index(b">") + 1
        line, self._rx = self._rx[:end].strip(), self._rx[end:]
        if line != reply:
            raise can.CanInitializationError(f"socketcand: expected {reply!r}, got {line!r}")

    def _handshake(self, channel: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        self._expect(b"< hi >", deadline)
        self._sock.sendall(b"< open %s >" % channel.encode("ascii"))
        self._expect(b"< ok >", deadline)
        self._sock.sendall(b"< rawmode >")
        self._expect(b"< ok >", deadline)

    # -- filters ---------------------------------------------------------------------------------
    def _apply_filters(self, filters) -> None:
        self._filter_list = compile_filters(filters)

    def _accepts(self, can_id: int, extended: bool) -> bool:
        return filters_accept(self._filter_list, can_id, extended)

    # -- receive ---------------------------------------------------------------------------------
    def _read(self, timeout: float | None) -> None:
        """Wait up to ``timeout`` (None: forever) for data and parse every complete line."""
        if self._tx:
            self._flush()
        try:
            chunk = self._sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            if timeout is not None and timeout <= 0:
                return
            if not select.select([self._sock], [], [], timeout)[0]:
                return
            try:
                chunk = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
        except OSError as exc:
            raise can.CanOperationError(f"socketcand: receive failed: {exc}") from exc
        if not chunk:
            raise can.CanOperationError("socketcand: the server closed the connection")
        self._parse(chunk)

    def _parse(self, chunk: bytes) -> None:
        lines = (self._rx + chunk).split(b">")
        rest = lines.pop()
        if len(rest) > MAX_LINE:
            self.malformed += 1
            rest = b""
        self._rx = rest
        append = self._frames.append
        for line in lines:
            start = line.rfind(b"<")  # resynchronise on the last line start (garbage before it)
            if start != 0:
                if start < 0 or line[:start].strip():
                    self.malformed += 1
                if start < 0:
                    continue
                line = line[start:]
            try:
                frame = _parse_line(line)
            except (ValueError, IndexError):
                self.malformed += 1
                continue
            if frame is not None:
                append(frame)

    def recv_frames(self, timeout: float | None = 0.0, max_frames: int | None = None) -> list[RxFrame]:
        """The frames received so far (at most ``max_frames``; the rest stay queued), waiting up
        to ``timeout`` [s] (None: forever) for the first; filtered by the bus filters. May
        return an empty list."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if not self._frames:
                self._read(None if deadline is None else max(deadline - time.monotonic(), 0.0))
            queued = self._frames
            if max_frames is None or len(queued) <= max_frames:
                frames, self._frames = list(queued), deque()
            else:
                frames = [queued.popleft() for _ in range(max(max_frames, 0))]
            if self._filter_list is not None:
                frames = [f for f in frames if self._accepts(f[0], f[2])]
            if frames or (deadline is not None and time.monotonic() >= deadline):
                return frames

    def _recv_internal(self, timeout: float | None):
        if not self._frames:
            self._read(timeout)
            if not self._frames:
                return None, False
        return frame_to_message(self._frames.popleft(), self.channel), False  # python-can filters

    # -- transmit --------------------------------------------------------------------------------
    def _flush(self) -> None:
        while self._tx:
            try:
                n = self._sock.send(self._tx)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                raise can.CanOperationError(f"socketcand: send failed: {exc}") from exc
            del self._tx[:n]

    def _write(self, payload: bytes, timeout: float | None) -> None:
        if len(self._tx) > MAX_TX_BUFFER:
            self._flush()
            if len(self._tx) > MAX_TX_BUFFER and timeout:
                select.select([], [self._sock], [], timeout)
                self._flush()
            if len(self._tx) > MAX_TX_BUFFER:
                raise can.CanOperationError("socketcand: transmit buffer full (the server does not read)")
        self._tx += payload
        self._flush()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send one frame (queued if the kernel buffer is full; see module docstring)."""
        self._write(_encode_send(msg.arbitration_id, msg.data[:msg.dlc], msg.is_extended_id), timeout)

    def send_frames(self, frames: Iterable[tuple[int, bytes]], extended: bool = False,
                    timeout: float | None = None) -> None:
        """Send ``(arbitration_id, data)`` frames in order, in one write."""
        self._write(b"".join([_encode_send(fid, data, extended) for fid, data in frames]), timeout)

    def fileno(self) -> int:
        """The TCP socket's descriptor (python-can's asyncio support selects on it)."""
        return self._sock.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        self._sock.close()
