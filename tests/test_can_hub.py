"""The loopback socketcand hub: protocol, isolation, bounded buffers, clean shutdown, CLI."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time

import can
import pytest

from autopilot.links.can.hub import CanHub, hub_bus_config, start_hub_process, start_hub_thread


def raw_client(port: int, channel: str = "vcan0", rawmode: bool = True) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port), timeout=2.0)
    assert s.recv(64) == b"< hi >"
    s.sendall(f"< open {channel} >".encode())
    assert s.recv(64) == b"< ok >"
    if rawmode:
        s.sendall(b"< rawmode >")
        assert s.recv(64) == b"< ok >"
    return s


def recv_until(s: socket.socket, marker: bytes, timeout: float = 2.0) -> bytes:
    s.settimeout(timeout)
    buf = b""
    while marker not in buf:
        chunk = s.recv(65536)
        if not chunk:
            break
        buf += chunk
    return buf


@pytest.fixture
def hub():
    h = start_hub_thread("127.0.0.1", 0)
    yield h
    h.stop()


def test_frames_go_to_the_other_clients_of_the_channel_only(hub):
    a, b, other = raw_client(hub.port), raw_client(hub.port), raw_client(hub.port, "can1")
    time.sleep(0.05)  # past the rawmode grace period
    a.sendall(b"< send 123 3 11 22 3 >< send 1ABCDEF0 0 >")
    got = recv_until(b, b"1ABCDEF0")
    assert b"< frame 123 " in got and got.split(b"< frame 123 ")[1].split()[1] == b"112203"
    assert b"< frame 1ABCDEF0 " in got
    for s in (a, other):
        s.settimeout(0.2)
        with pytest.raises(socket.timeout):
            s.recv(64)  # no echo of own frames, nothing across channels
    for s in (a, b, other):
        s.close()


def test_malformed_commands_get_an_error_and_the_connection_survives(hub):
    a, b = raw_client(hub.port), raw_client(hub.port)
    time.sleep(0.05)
    for bad in (b"< send 12345 1 1 >", b"< send 123 9 1 2 3 4 5 6 7 8 9 >", b"< send 123 2 1 >", b"< bogus >",
                b"< send 800 0 >"):
        a.sendall(bad)
        assert recv_until(a, b">").startswith(b"< error")
    a.sendall(b"< echo >")
    assert recv_until(a, b">") == b"< echo >"
    a.sendall(b"< send 7FF 1 ff >")
    assert b"< frame 7FF " in recv_until(b, b"7FF")
    assert hub.stats["errors"] == 5
    a.close()
    b.close()


def test_python_can_socketcand_client_roundtrip(hub):
    cfg = hub_bus_config(hub.port)
    with can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=hub.port, tcp_tune=True) as a, \
            can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=hub.port) as b:
        time.sleep(0.05)
        a.send(can.Message(arbitration_id=0x101, data=bytes(range(8)), is_extended_id=False))
        a.send(can.Message(arbitration_id=0x18FF0102, data=b"\x01", is_extended_id=True))
        m1, m2 = b.recv(2.0), b.recv(2.0)
        assert (m1.arbitration_id, bytes(m1.data), m1.is_extended_id) == (0x101, bytes(range(8)), False)
        assert (m2.arbitration_id, bytes(m2.data), m2.is_extended_id) == (0x18FF0102, b"\x01", True)
        assert a.recv(0.1) is None
    assert cfg["port"] == hub.port and cfg["host"] == "127.0.0.1"


def test_a_client_that_does_not_read_is_bounded_and_does_not_hold_up_the_others():
    h = CanHub("127.0.0.1", 0, max_client_buffer=4096).start()
    try:
        sender, slow, fast = raw_client(h.port), raw_client(h.port), raw_client(h.port)
        slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        time.sleep(0.05)
        n = 20000
        sender.sendall(b"".join(b"< send 100 8 1 2 3 4 5 6 7 %x >" % (i & 0xFF) for i in range(n)))
        got = 0
        fast.settimeout(5.0)
        buf = b""
        while got < n:
            chunk = fast.recv(1 << 20)
            assert chunk
            buf += chunk
            got = buf.count(b"< frame ")
        assert got == n  # the reading client got everything
        assert h.stats["dropped"] > 0  # the stalled one was cut off at its bound
        for s in (sender, slow, fast):
            s.close()
    finally:
        h.stop()


def test_stop_closes_every_connection_and_frees_the_port():
    h = start_hub_thread("127.0.0.1", 0)
    c = raw_client(h.port)
    port = h.port
    h.stop()
    assert not h._thread.is_alive()
    c.settimeout(2.0)
    assert c.recv(64) == b""  # closed by the hub
    c.close()
    again = CanHub("127.0.0.1", port)  # the port can be bound again
    again.stop()


def test_hub_subprocess_and_sigterm_shutdown():
    hp = start_hub_process("127.0.0.1", 0)
    try:
        c = raw_client(hp.port)
        c.close()
    finally:
        assert hp.stop() == 0


@pytest.mark.skipif(shutil.which("auv-can-hub") is None and not (
        __import__("pathlib").Path(sys.executable).parent / "auv-can-hub").exists(), reason="console script not installed")
def test_console_script_options():
    exe = shutil.which("auv-can-hub") or str(__import__("pathlib").Path(sys.executable).parent / "auv-can-hub")
    out = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and "--host" in out.stdout and "--port" in out.stdout and "127.0.0.1" in out.stdout
    p = subprocess.Popen([exe, "--port", "0"], stdout=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("auv-can-hub listening on 127.0.0.1:")
        raw_client(int(line.rsplit(":", 1)[1])).close()
    finally:
        p.terminate()
        assert p.wait(10) == 0
        p.stdout.close()
