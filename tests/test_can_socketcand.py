"""Our socketcand client (SocketcandBus) and the hub's in-process local bus (HubLocalBus).

Peers are real: python-can's own socketcand client, the hub over TCP, and (for faults a
well-behaved server never produces) a small socketcand server written here on a real socket.
"""

from __future__ import annotations

import socket
import threading
import time

import can
import pytest

from autopilot.links.can import protocol as P
from autopilot.links.can.buslog import BusLogger
from autopilot.links.can.hub import CanHub, start_hub_thread
from autopilot.links.can.link import CanVehicleLink
from autopilot.links.can.peer import reference_state
from autopilot.links.can.socketcand import MAX_TX_BUFFER, SocketcandBus
from autopilot.links.can.vehicle import CanNavPublisher


@pytest.fixture
def hub():
    h = start_hub_thread("127.0.0.1", 0)
    yield h
    h.stop()


def _wait_frames(bus, n, timeout=2.0):
    got, deadline = [], time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        got += bus.recv_frames(0.05)
    return got


def test_interoperates_with_python_cans_own_client_both_ways(hub):
    ours = SocketcandBus("vcan0", "127.0.0.1", hub.port)
    stock = can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=hub.port)
    try:
        time.sleep(0.05)  # the hub's raw-mode grace period (python-can's client needs it)
        ours.send_frames([(0x123, b"\x01\x02\x03"), (0x7FF, b"")])
        ours.send(can.Message(arbitration_id=0x1ABCDEF0, data=bytes(range(8)), is_extended_id=True))
        got = [stock.recv(2.0) for _ in range(3)]
        assert [(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in got] == [
            (0x123, b"\x01\x02\x03", False), (0x7FF, b"", False), (0x1ABCDEF0, bytes(range(8)), True)]
        stock.send(can.Message(arbitration_id=0x080, data=b"\xaa\x0b", is_extended_id=False))
        frames = _wait_frames(ours, 1)
        assert [(f[0], f[1], f[2], f[3]) for f in frames] == [(0x080, b"\xaa\x0b", False, False)]
        assert frames[0][4] > 1e9  # the server's wall-clock timestamp
        stock.send(can.Message(arbitration_id=0x081, data=b"\x01", is_extended_id=False))
        msg = ours.recv(2.0)  # the generic python-can path of the same bus
        assert msg.arbitration_id == 0x081 and bytes(msg.data) == b"\x01" and msg.channel == "vcan0"
        assert ours.malformed == 0
    finally:
        ours.shutdown()
        stock.shutdown()


def test_filters_and_max_frames(hub):
    rx = SocketcandBus("vcan0", "127.0.0.1", hub.port, can_filters=[{"can_id": 0x100, "can_mask": 0x7F0}])
    tx = SocketcandBus("vcan0", "127.0.0.1", hub.port)
    try:
        time.sleep(0.05)
        tx.send_frames([(0x100 + i, bytes([i])) for i in range(8)] + [(0x200, b"x"), (0x10F, b"y")])
        got = _wait_frames(rx, 9)
        assert [f[0] for f in got] == [*range(0x100, 0x108), 0x10F]  # in order, 0x200 filtered out
        assert rx.recv_frames(0.1) == []
        # max_frames: the rest stays queued for the next call
        tx.send_frames([(0x100, b"a"), (0x101, b"b"), (0x102, b"c")])
        time.sleep(0.1)
        one = rx.recv_frames(0.5, max_frames=1)
        assert [f[0] for f in one] == [0x100]
        assert [f[0] for f in _wait_frames(rx, 2)] == [0x101, 0x102]
    finally:
        rx.shutdown()
        tx.shutdown()


class ScriptedServer:
    """A socketcand server on a real socket that says what a test tells it to."""

    def __init__(self, open_reply: bytes = b"< ok >"):
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.open_reply = open_reply
        self.conn = None
        self.ready = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        self.conn, _ = self.listener.accept()
        self.conn.sendall(b"< hi >")
        self._expect(b"< open vcan0 >")
        self.conn.sendall(self.open_reply)
        if self.open_reply == b"< ok >":
            self._expect(b"< rawmode >")
            self.conn.sendall(b"< ok >")
        self.ready.set()

    def _expect(self, line: bytes):
        buf = b""
        while not buf.endswith(b">"):
            buf += self.conn.recv(1)
        assert buf == line

    def close(self):
        if self.conn is not None:
            self.conn.close()
        self.listener.close()


def test_lines_split_anywhere_garbage_and_error_frames():
    srv = ScriptedServer()
    bus = SocketcandBus("vcan0", "127.0.0.1", srv.port)
    try:
        assert srv.ready.wait(2)
        stream = (b"< frame 080 1.000000 0102 >< bogus line >< frame 081 1.5 >"
                  b"< frame 082 2.000000 ZZ >< error 1F334455 2.5 >< frame 1ABCDEF0 3.000000 FF >")
        for i in range(0, len(stream), 7):  # TCP segments that cut lines at arbitrary bytes
            srv.conn.sendall(stream[i:i + 7])
            time.sleep(0.002)
        frames = _wait_frames(bus, 4)
        assert [(f[0], f[1], f[2], f[3]) for f in frames] == [
            (0x080, b"\x01\x02", False, False), (0x081, b"", False, False),
            (0x1F334455, b"\x00", True, True), (0x1ABCDEF0, b"\xff", True, False)]
        assert bus.malformed == 2  # the bogus line and the bad hex
        srv.conn.sendall(b"<" + b"x" * 5000)  # no end marker: dropped, the bus carries on
        srv.conn.sendall(b"< frame 083 4.0 01 >")
        assert [f[0] for f in _wait_frames(bus, 1)] == [0x083]  # resynchronised on its "<"
        assert bus.malformed == 3
    finally:
        bus.shutdown()
        srv.close()


def test_refused_handshake_is_an_initialization_error():
    srv = ScriptedServer(open_reply=b"< error could not open bus >")
    with pytest.raises(can.CanInitializationError, match="expected"):
        SocketcandBus("vcan0", "127.0.0.1", srv.port, connect_timeout_s=2.0)
    srv.close()


def test_a_server_that_goes_away_raises_and_the_link_counts_it_and_ages_the_nav():
    srv = ScriptedServer()
    bus = SocketcandBus("vcan0", "127.0.0.1", srv.port)
    link = CanVehicleLink.from_bus(bus)
    try:
        assert srv.ready.wait(2)
        nav = P.codec("nav").encode(P.nav_values(1, 0.01, reference_state(1), P.NAV_ALL_VALID), 0)
        srv.conn.sendall(b"".join(b"< frame %03X 1.0 %s >" % (i, d.hex().encode()) for i, d in nav))
        assert link.poll(0.0, timeout_s=2.0) == 1 and link.latest_nav().tick == 1
        srv.conn.close()
        t0 = time.monotonic()
        assert link.poll(0.5, timeout_s=0.3) == 0
        assert time.monotonic() - t0 >= 0.29  # a dead bus: the lock-step wait is kept, not a hot spin
        assert link.stats.bus_errors >= 1
        assert link.latest_nav().tick == 1 and link.nav_age_s(0.5) == pytest.approx(0.5)  # kept, ageing
        with pytest.raises(can.CanOperationError):
            bus.recv_frames(0.1)
    finally:
        link.close()
        srv.close()


def test_send_does_not_block_on_a_server_that_stops_reading():
    srv = ScriptedServer()
    bus = SocketcandBus("vcan0", "127.0.0.1", srv.port)
    try:
        assert srv.ready.wait(2)
        group = [(0x100 + i, bytes(8)) for i in range(7)]
        refused_after = None
        for n in range(100000):
            try:
                bus.send_frames(group, timeout=0.0)
            except can.CanOperationError as exc:
                assert "transmit buffer full" in str(exc)
                refused_after = n
                break
        assert refused_after is not None  # refused, not blocked, once the queue is full
        assert len(bus._tx) <= MAX_TX_BUFFER + 7 * 40
        # the queued bytes go out once the server reads again, with no line torn apart
        srv.conn.settimeout(2.0)
        got = b""
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (bus._tx or not got.endswith(b">")):
            got += srv.conn.recv(1 << 20)
            bus.recv_frames(0.0)  # any call flushes what is queued
        assert got.count(b"< send ") == got.count(b">") and got.count(b">") % 7 == 0
    finally:
        bus.shutdown()
        srv.close()


# -- the hub's local bus ---------------------------------------------------------------------------

def test_local_bus_drives_a_threadless_hub_for_tcp_peers():
    hub = CanHub()  # no start(): the local bus's calls serve it
    local = hub.local_bus("vcan0")
    other_channel = hub.local_bus("can1")
    box: dict = {}

    def connect():
        box["bus"] = SocketcandBus("vcan0", "127.0.0.1", hub.port)

    t = threading.Thread(target=connect)
    t.start()
    deadline = time.monotonic() + 5
    while t.is_alive() and time.monotonic() < deadline:
        local.recv_frames(0.01)  # the TCP client's handshake is served from here
    t.join(1)
    remote = box["bus"]
    try:
        local.send_frames([(0x080, b"\x01\x02")])
        got = []
        while not got and time.monotonic() < deadline:
            local.recv_frames(0.0)
            got = remote.recv_frames(0.01)
        assert [(f[0], f[1]) for f in got] == [(0x080, b"\x01\x02")]
        remote.send_frames([(0x040, b"\x03")])
        frames = local.recv_frames(2.0)
        assert [(f[0], f[1], f[2], f[3]) for f in frames] == [(0x040, b"\x03", False, False)]
        assert other_channel.recv_frames(0.05) == [] and local.recv_frames(0.05) == []  # no echo, no crossing
        assert hub.stats["frames_in"] == 2 and hub.stats["frames_out"] == 2
    finally:
        remote.shutdown()
        local.shutdown()
        other_channel.shutdown()
        hub.stop()
    with pytest.raises(can.CanOperationError):
        local.recv_frames(0.0)


def test_local_buses_of_one_hub_and_the_python_can_message_path(hub):
    a, b = hub.local_bus("vcan0"), hub.local_bus("vcan0", can_filters=[{"can_id": 0x080, "can_mask": 0x7F8}])
    try:
        a.send(can.Message(arbitration_id=0x081, data=b"\x05", is_extended_id=False))
        a.send(can.Message(arbitration_id=0x300, data=b"\x06", is_extended_id=False))
        msg = b.recv(1.0)
        assert msg.arbitration_id == 0x081 and bytes(msg.data) == b"\x05"
        assert b.recv(0.05) is None  # 0x300 filtered
        with pytest.raises(can.CanOperationError):
            a.send(can.Message(arbitration_id=0x1, is_remote_frame=True))
    finally:
        a.shutdown()
        b.shutdown()


def test_a_publisher_on_a_local_bus_and_a_link_over_tcp_exchange_groups(tmp_path):
    hub = CanHub()
    pub = CanNavPublisher(bus=hub.local_bus("vcan0"), log_path=tmp_path / "bridge.log")
    box: dict = {}
    t = threading.Thread(target=lambda: box.setdefault("link", CanVehicleLink(
        {"interface": "socketcand", "channel": "vcan0", "host": "127.0.0.1", "port": hub.port},
        log_path=tmp_path / "ap.log")))
    t.start()
    while t.is_alive():
        pub.poll()
    link = box["link"]
    try:
        for k in range(20):
            pub.send_nav(k, k * 0.01, reference_state(k))
            while link.poll(k * 0.01) == 0:
                pub.poll()
            assert link.latest_nav().tick == k
            link.send_commands(k, [float(k)] * 5)
            cmd = pub.receive_commands(k, timeout_s=2.0)
            assert cmd is not None and cmd.thrusts[:5] == (float(k),) * 5
        assert link.stats.rejected == 0 and pub.cmd_stats.rejected == 0
    finally:
        link.close()
        pub.close()
        hub.stop()
    for name, rx_ids in (("ap.log", set(P.codec("nav").ids)), ("bridge.log", set(P.codec("cmd").ids))):
        msgs = list(can.LogReader(str(tmp_path / name)))
        assert len(msgs) == 20 * 7 + 20 * 4
        assert all(m.is_rx == (m.arbitration_id in rx_ids) for m in msgs)
        stamps = [m.timestamp for m in msgs]
        assert stamps == sorted(stamps)


def test_batch_logging_writes_what_python_cans_candump_writer_writes(tmp_path):
    frames = [(0x080, b"\x01\x02\x03", False, False, 5.0), (0x1ABCDEF0, b"", True, False, 5.0),
              (0x1F334455, b"\x00", True, True, 5.0)]
    fast = BusLogger(tmp_path / "fast.log", channel="vcan0")
    fast.log_rx_frames(frames)
    fast.log_tx_frames([(0x081, b"\xff")])
    fast.close()
    ref = can.Logger(str(tmp_path / "ref.log"))
    for i, d, e, err, _ in frames:
        ref.on_message_received(can.Message(timestamp=1.0, arbitration_id=i, data=d, is_extended_id=e,
                                            is_error_frame=err, is_rx=True, channel="vcan0"))
    ref.on_message_received(can.Message(timestamp=1.0, arbitration_id=0x081, data=b"\xff", is_extended_id=False,
                                        is_rx=False, channel="vcan0"))
    ref.stop()

    def strip_time(path):
        return [line.split(" ", 1)[1] for line in path.read_text().splitlines()]

    assert strip_time(tmp_path / "fast.log") == strip_time(tmp_path / "ref.log")
    back = list(can.LogReader(str(tmp_path / "fast.log")))
    assert [(m.arbitration_id, bytes(m.data), m.is_rx) for m in back if not m.is_error_frame] == [
        (0x080, b"\x01\x02\x03", True), (0x1ABCDEF0, b"", True), (0x081, b"\xff", False)]
