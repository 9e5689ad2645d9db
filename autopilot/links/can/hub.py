"""A loopback CAN hub speaking the socketcand protocol (raw mode), for machines without SocketCAN.

Its clients connect with a bus configuration like ``{"interface": "socketcand", "host":
"127.0.0.1", "port": P, "channel": "vcan0"}`` (see :func:`hub_bus_config`), which
:func:`~autopilot.links.can.bus.open_bus` opens as a
:class:`~autopilot.links.can.socketcand.SocketcandBus`; python-can's own ``socketcand`` client
works too. A real ``socketcand`` on a Linux box serving a real ``can0`` replaces the hub
unchanged.

What it implements of the socketcand ASCII protocol: greeting ``< hi >``; ``< open CH >`` ->
``< ok >``; ``< rawmode >`` -> ``< ok >``; ``< echo >`` -> ``< echo >``; in raw mode
``< send ID DLC B0 B1 ... >`` is delivered to every *other* raw-mode client that opened the same
channel as ``< frame ID SECONDS.MICROS HEXDATA >`` (like a CAN bus: a sender does not receive
its own frame). Classic CAN only (DLC 0-8), 11-bit (3 hex digits) and 29-bit (8 digits) ids.
Malformed commands are answered with ``< error ... >`` and counted.

Bounded buffers: each client's outgoing queue is limited (``max_client_buffer`` bytes, default
1 MiB, about 30 000 frames, plus a fixed 256 KiB kernel send buffer); frames for a client whose
queue is full are dropped for that client only and counted (``stats["dropped"]``), as a CAN
controller's receive overflow would. An incoming line longer than 4 KiB closes that client.
Forwarding to a new raw-mode client starts 20 ms after its ``< ok >`` (frames are queued
meanwhile, not lost), so the ``ok`` and the first frames never share one TCP read (python-can's
client reads its handshake replies whole).

Two ways to run it: served by a thread or a process (:meth:`CanHub.start`,
:func:`start_hub_process`, ``auv-can-hub``), or *driven* by a program that is itself on the bus
through a :class:`HubLocalBus` (:meth:`CanHub.local_bus`): the SIL bridge hosts the hub this way,
so its frames reach the daemon with one socket hop and one process wake-up instead of two, and
every call on the local bus serves the TCP clients too.

API: :class:`CanHub` (``start()`` in a thread, ``poll()`` one round, ``local_bus()``, ``stop()``
clean shutdown, context manager), :class:`HubLocalBus`, :func:`start_hub_thread`,
:func:`start_hub_process` (a subprocess), :func:`main` (console script ``auv-can-hub --host
127.0.0.1 --port 29536``).
"""

from __future__ import annotations

import argparse
import binascii
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from typing import Sequence

import can

from .socketcand import compile_filters, filters_accept, frame_to_message

DEFAULT_PORT = 29536  # socketcand's default
DEFAULT_MAX_CLIENT_BUFFER = 1 << 20
MAX_LINE = 4096
RAWMODE_GRACE_S = 0.02
KERNEL_SNDBUF = 256 * 1024


class _Client:
    __slots__ = ("sock", "inbuf", "outbuf", "channel", "raw", "hold_until", "dropped", "want_write", "addr")

    def __init__(self, sock: socket.socket, addr) -> None:
        self.sock = sock
        self.addr = addr
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.channel: str | None = None
        self.raw = False
        self.hold_until = 0.0
        self.dropped = 0
        self.want_write = False


def hub_bus_config(port: int, channel: str = "vcan0", host: str = "127.0.0.1") -> dict:
    """The bus configuration for a client of a hub on ``host:port``."""
    return {"interface": "socketcand", "channel": channel, "host": host, "port": int(port)}


class CanHub:
    """The hub server. ``port=0`` picks a free port (read :attr:`port` after construction)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0,
                 max_client_buffer: int = DEFAULT_MAX_CLIENT_BUFFER) -> None:
        self.max_client_buffer = int(max_client_buffer)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(64)
        self._listener.setblocking(False)
        self.host, self.port = self._listener.getsockname()[:2]
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._listener, selectors.EVENT_READ, None)
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._clients: dict[int, _Client] = {}
        self._held: list[_Client] = []
        self._dirty: set[_Client] = set()
        self._stop = False
        self._closed = False
        self._serving = False  # serve_forever runs (in a thread or a process's main loop)
        self._lock = threading.RLock()  # a local bus's caller and the serving thread may both poll
        self._cond = threading.Condition(self._lock)  # frames for local buses of a served hub
        self._locals_woken = False
        self._locals: list[HubLocalBus] = []
        self._thread: threading.Thread | None = None
        self.stats = {"clients": 0, "frames_in": 0, "frames_out": 0, "dropped": 0, "errors": 0}

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> "CanHub":
        """Serve in a daemon thread; returns self."""
        self._serving = True  # before the thread runs: local buses made now must wait for it, not poll
        self._thread = threading.Thread(target=self.serve_forever, name="auv-can-hub", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving, close every connection and the listening socket (idempotent)."""
        self._stop = True
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        elif not self._serving:
            with self._lock:  # driven by local buses: nobody else will close
                if not self._closed:
                    self._close_all()

    def __enter__(self) -> "CanHub":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- main loop -------------------------------------------------------------------------------
    def serve_forever(self) -> None:
        """Serve until :meth:`stop` (what :meth:`start`'s thread and ``auv-can-hub`` run)."""
        self._serving = True
        try:
            while not self._stop:
                self.poll(None)
        finally:
            with self._lock:
                self._close_all()

    def poll(self, timeout: float | None = 0.0) -> None:
        """One round of serving: wait up to ``timeout`` [s] (None: until something happens) for
        connections and data, and forward what arrived. A hub with a local bus and no thread of
        its own is driven this way by the local bus's calls (see :meth:`local_bus`). The wait
        itself is outside the hub's lock, so local buses of a served hub are never held up."""
        if self._closed:
            return
        with self._lock:
            if self._held:
                hold = max(0.0, min(c.hold_until for c in self._held) - time.monotonic())
                timeout = hold if timeout is None else min(timeout, hold)
        try:
            events = self._sel.select(timeout)
        except (OSError, ValueError):  # stopped by another thread meanwhile
            return
        with self._lock:
            if self._closed:
                return
            for key, mask in events:
                if key.data is None:
                    self._accept()
                elif key.data == "wake":
                    try:
                        self._wake_r.recv(64)
                    except OSError:
                        pass
                else:
                    client = key.data
                    if mask & selectors.EVENT_READ and client.sock.fileno() in self._clients:
                        self._read(client)
                    if mask & selectors.EVENT_WRITE and client.sock.fileno() in self._clients:
                        self._flush(client)
            if self._held:
                now = time.monotonic()
                for c in [c for c in self._held if c.hold_until <= now]:
                    self._held.remove(c)
                    c.raw = True
                    if c.sock.fileno() in self._clients:
                        self._flush(c)
            if self._locals_woken:
                self._locals_woken = False
                self._cond.notify_all()

    def local_bus(self, channel: str = "vcan0", can_filters=None) -> "HubLocalBus":
        """A python-can bus on ``channel`` inside this process: its frames go to the TCP clients
        of the channel (and to other local buses) and theirs come to it, with no socket and no
        thread in between. Each of its calls runs :meth:`poll`, so a hub that only serves local
        buses and TCP peers needs no thread of its own (:class:`HubLocalBus`)."""
        return HubLocalBus(self, channel, can_filters=can_filters)

    def _attach(self, bus: "HubLocalBus") -> None:
        with self._lock:
            self._locals.append(bus)

    def _detach(self, bus: "HubLocalBus") -> None:
        with self._lock:
            if bus in self._locals:
                self._locals.remove(bus)

    def _deliver_local(self, sender: "HubLocalBus", frames) -> None:
        """Frames ``(id, data, extended)`` sent by a local bus, to everyone else on its channel."""
        with self._lock:
            if self._closed:
                raise OSError("the hub is stopped")
            ts = time.time()
            for can_id, data, ext in frames:
                self.stats["frames_in"] += 1
                self._forward(sender, sender.channel, can_id, bytes(data), ext, ts)
            dirty, self._dirty = self._dirty, set()
            for other in dirty:
                if other.sock.fileno() in self._clients:
                    self._flush(other)
            if self._locals_woken:
                self._locals_woken = False
                self._cond.notify_all()
        if not self._serving:
            self.poll(0.0)  # a driven hub: take in what the TCP clients sent meanwhile

    def _close_all(self) -> None:
        self._closed = True
        self._cond.notify_all()
        for c in list(self._clients.values()):
            self._drop(c)
        for s in (self._listener, self._wake_r, self._wake_w):
            try:
                self._sel.unregister(s)
            except (KeyError, ValueError, OSError):
                pass
            s.close()
        self._sel.close()

    def _accept(self) -> None:
        try:
            sock, addr = self._listener.accept()
        except (BlockingIOError, OSError):
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # a fixed kernel send buffer keeps the per-client bound meaningful (no autotuning to MiBs)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, KERNEL_SNDBUF)
        c = _Client(sock, addr)
        self._clients[sock.fileno()] = c
        self._sel.register(sock, selectors.EVENT_READ, c)
        self.stats["clients"] += 1
        self._queue(c, b"< hi >", force=True)

    def _drop(self, c: _Client) -> None:
        fd = c.sock.fileno()
        if fd in self._clients:
            del self._clients[fd]
            try:
                self._sel.unregister(c.sock)
            except (KeyError, ValueError):
                pass
        if c in self._held:
            self._held.remove(c)
        c.sock.close()

    def _read(self, c: _Client) -> None:
        try:
            data = c.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(c)
            return
        buf = c.inbuf
        buf += data
        start = 0
        while True:
            end = buf.find(b">", start)
            if end < 0:
                break
            self._command(c, bytes(buf[start:end + 1]))
            start = end + 1
            if c.sock.fileno() < 0:
                break
        # everything this read produced goes out in one write per receiving client
        dirty, self._dirty = self._dirty, set()
        for other in dirty:
            if other.sock.fileno() in self._clients:
                self._flush(other)
        if c.sock.fileno() < 0:
            return
        del buf[:start]
        if len(buf) > MAX_LINE:
            self.stats["errors"] += 1
            self._drop(c)

    def _command(self, c: _Client, line: bytes) -> None:
        lt = line.find(b"<")
        if lt < 0:
            self.stats["errors"] += 1
            return
        parts = line[lt + 1:-1].split()
        if not parts:
            self.stats["errors"] += 1
            return
        cmd = parts[0]
        if cmd == b"send" and c.channel is not None:
            self._send(c, parts)
        elif cmd == b"open" and len(parts) == 2:
            c.channel = parts[1].decode("ascii", "replace")
            self._queue(c, b"< ok >", force=True)
        elif cmd == b"rawmode" and c.channel is not None:
            self._queue(c, b"< ok >", force=True)
            c.raw = False
            c.hold_until = time.monotonic() + RAWMODE_GRACE_S
            self._held.append(c)
        elif cmd == b"echo":
            self._queue(c, b"< echo >", force=True)
        else:
            self.stats["errors"] += 1
            self._queue(c, b"< error unsupported command >", force=True)

    def _send(self, c: _Client, parts: list[bytes]) -> None:
        try:
            ident = parts[1]
            if len(ident) not in (3, 8):
                raise ValueError("id")
            can_id = int(ident, 16)
            if (len(ident) == 3 and can_id > 0x7FF) or can_id > 0x1FFFFFFF:
                raise ValueError("id range")
            dlc = int(parts[2], 16)
            tokens = parts[3:]
            if not 0 <= dlc <= 8 or len(tokens) != dlc:
                raise ValueError("dlc")
            if all(len(t) == 2 for t in tokens):  # the usual zero-padded form: one C call
                data = bytes.fromhex(b"".join(tokens).decode("ascii"))
            else:  # clients may send "a" for 0x0a (python-can's does)
                data = bytes(int(b, 16) for b in tokens)
                if any(len(t) > 2 for t in tokens):
                    raise ValueError("byte")
        except (IndexError, ValueError):
            self.stats["errors"] += 1
            self._queue(c, b"< error malformed send >", force=True)
            return
        self.stats["frames_in"] += 1
        self._forward(c, c.channel, can_id, data, len(ident) == 8, time.time())

    def _forward(self, sender, channel: str, can_id: int, data: bytes, extended: bool, ts: float) -> None:
        """One frame from ``sender`` (a TCP client or a local bus) to the others on ``channel``."""
        out = None
        for other in self._clients.values():
            if other is sender or other.channel != channel or (not other.raw and other not in self._held):
                continue
            if out is None:
                ident = b"%08X" % can_id if extended else b"%03X" % can_id
                out = b"< frame %s %.6f %s >" % (ident, ts, binascii.hexlify(data).upper())
            self._queue(other, out)
        for bus in self._locals:
            if bus is not sender and bus.channel == channel:
                bus._frames.append((can_id, data, extended, False, ts))
                self.stats["frames_out"] += 1
                self._locals_woken = True

    def _queue(self, c: _Client, payload: bytes, force: bool = False) -> None:
        if not force and len(c.outbuf) + len(payload) > self.max_client_buffer:
            self._flush(c)  # make room in the kernel first; drop only if the client really lags
            if len(c.outbuf) + len(payload) > self.max_client_buffer or c.sock.fileno() not in self._clients:
                c.dropped += 1
                self.stats["dropped"] += 1
                return
        c.outbuf += payload
        if force:
            self._flush(c)  # handshake replies at once
        else:
            self.stats["frames_out"] += 1
            self._dirty.add(c)

    def _flush(self, c: _Client) -> None:
        if c in self._held:
            return  # frames wait for the end of the grace period
        while c.outbuf:
            try:
                n = c.sock.send(c.outbuf)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError:
                self._drop(c)
                return
            if n == 0:
                break
            del c.outbuf[:n]
        want = bool(c.outbuf)
        if want != c.want_write and c.sock.fileno() in self._clients:
            c.want_write = want
            self._sel.modify(c.sock, selectors.EVENT_READ | (selectors.EVENT_WRITE if want else 0), c)


class HubLocalBus(can.BusABC):
    """A python-can bus attached to a :class:`CanHub` in the same process (:meth:`CanHub.local_bus`).

    It behaves as a socketcand client of the hub would (frames of other clients of its channel in,
    its frames out to them; no echo of its own), and has the same batch methods as
    :class:`~autopilot.links.can.socketcand.SocketcandBus` (``send_frames``, ``recv_frames``), but
    exchanges frames with the hub by function call: a simulator that hosts the bus saves a socket
    hop and a process wake-up each way. Every call serves the hub (:meth:`CanHub.poll`), so the
    thread that uses the bus drives the hub; waiting in ``recv``/``recv_frames`` is waiting in the
    hub's ``select``. Thread-safe (the hub's lock)."""

    def __init__(self, hub: CanHub, channel: str = "vcan0", can_filters=None, **kwargs) -> None:
        self.hub = hub
        self.channel = channel
        self.channel_info = f"local bus on {channel} of the hub on {hub.host}:{hub.port}"
        self._frames: deque = deque()
        self._filter_list = None
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        hub._attach(self)

    def _apply_filters(self, filters) -> None:
        self._filter_list = compile_filters(filters)

    def _accepts(self, can_id: int, extended: bool) -> bool:
        return filters_accept(self._filter_list, can_id, extended)

    def _wait(self, timeout: float | None) -> None:
        """Until a frame is queued here or ``timeout`` [s] has passed (None: forever): serve the
        hub (a driven hub), or wait for its thread to queue one (a served hub)."""
        hub = self.hub
        deadline = None if timeout is None else time.monotonic() + timeout
        if hub._serving:
            with hub._cond:
                while not self._frames and not hub._closed:
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return
                    hub._cond.wait(remaining)
        else:
            hub.poll(0.0)
            while not self._frames and not hub._closed:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return
                hub.poll(remaining)
        if hub._closed and not self._frames:
            raise can.CanOperationError("the hub is stopped")

    def recv_frames(self, timeout: float | None = 0.0, max_frames: int | None = None) -> list:
        """Frames ``(id, data, is_extended_id, is_error_frame, timestamp)`` received so far (at
        most ``max_frames``), waiting up to ``timeout`` [s] for the first; filtered."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            self._wait(None if deadline is None else max(deadline - time.monotonic(), 0.0))
            with self.hub._lock:
                queued = self._frames
                n = len(queued) if max_frames is None else min(len(queued), max(max_frames, 0))
                frames = [queued.popleft() for _ in range(n)]
            if self._filter_list is not None:
                frames = [f for f in frames if self._accepts(f[0], f[2])]
            if frames or (deadline is not None and time.monotonic() >= deadline):
                return frames

    def _recv_internal(self, timeout: float | None):
        self._wait(timeout)
        with self.hub._lock:
            if not self._frames:
                return None, False
            frame = self._frames.popleft()
        return frame_to_message(frame, self.channel), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd or msg.is_remote_frame or msg.is_error_frame or msg.dlc > 8:
            raise can.CanOperationError("the hub carries classic data frames only")
        self.hub._deliver_local(self, [(msg.arbitration_id, msg.data[:msg.dlc], msg.is_extended_id)])

    def send_frames(self, frames, extended: bool = False, timeout: float | None = None) -> None:
        """Send ``(arbitration_id, data)`` frames in order (one write per receiving client)."""
        self.hub._deliver_local(self, [(fid, data, extended) for fid, data in frames])

    def shutdown(self) -> None:
        super().shutdown()
        self.hub._detach(self)


def start_hub_thread(host: str = "127.0.0.1", port: int = 0, **kwargs) -> CanHub:
    """Start a hub in a daemon thread of this process; ``hub.port``, ``hub.stop()``."""
    return CanHub(host, port, **kwargs).start()


class HubProcess:
    """A hub in a child process (:func:`start_hub_process`). ``port``, ``stop()``, context manager."""

    def __init__(self, proc: subprocess.Popen, host: str, port: int) -> None:
        self.proc, self.host, self.port = proc, host, port

    def bus_config(self, channel: str = "vcan0") -> dict:
        return hub_bus_config(self.port, channel, self.host)

    def stop(self, timeout: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode

    def __enter__(self) -> "HubProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_hub_process(host: str = "127.0.0.1", port: int = 0, timeout: float = 15.0) -> HubProcess:
    """Start the hub (``auv-can-hub``'s ``main``) in a child process; returns once it listens."""
    code = "import sys; from autopilot.links.can.hub import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, "--host", host, "--port", str(port)],
                            stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    deadline = time.monotonic() + timeout
    lines = []
    while time.monotonic() < deadline and len(lines) < 50:
        line = proc.stdout.readline() if proc.stdout else ""
        if not line:
            break
        lines.append(line)
        if line.startswith("auv-can-hub listening on"):
            return HubProcess(proc, host, int(line.rsplit(":", 1)[1]))
    proc.kill()
    proc.wait()
    raise RuntimeError(f"auv-can-hub did not start: {''.join(lines)!r}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-can-hub", description="Loopback CAN hub speaking the socketcand protocol.")
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}; 0 = any free)")
    ap.add_argument("--max-client-buffer", type=int, default=DEFAULT_MAX_CLIENT_BUFFER,
                    help="bytes queued per client before frames to it are dropped")
    ap.add_argument("-v", "--verbose", action="store_true", help="print statistics on exit")
    args = ap.parse_args(argv)
    hub = CanHub(args.host, args.port, args.max_client_buffer)

    def _term(signum, frame):  # noqa: ARG001
        hub.stop(timeout=0)

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)
    print(f"auv-can-hub listening on {hub.host}:{hub.port}", flush=True)
    hub.serve_forever()
    if args.verbose:
        print(f"auv-can-hub stopped: {hub.stats}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
