"""``auv-can`` bench tools against a ``dronecan`` ESC node (python-can virtual bus, another thread)."""

from __future__ import annotations

import itertools
import time

import can
import pytest

from autopilot.links.can.dronecan import tools
from autopilot.links.can.dronecan.peer import FakeActuatorNodes
from tests.dronecan_support import VehicleSide, wait_until

_channels = itertools.count()


@pytest.fixture
def esc_node():
    channel = f"auv-can-tools-{next(_channels)}"
    peer = FakeActuatorNodes(can.Bus(interface="virtual", channel=channel), 4, reversible=[True, False, True, True])
    side = VehicleSide({"interface": "virtual", "channel": channel}, peer, nav_rate_hz=10.0)
    side.start()
    yield channel, peer
    side.stop()
    peer.close()


def test_nodes_lists_the_esc_node_with_its_name(esc_node, capsys):
    channel, _ = esc_node
    assert tools.main(["nodes", "--interface", "virtual", "--channel", channel]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("20 "))
    assert "OK" in line and "OPERATIONAL" in line and "org.auv.fake_esc" in line


def test_spin_drives_one_esc_then_zeroes_and_disarms(esc_node, capsys):
    channel, peer = esc_node
    t0 = time.monotonic()
    assert tools.main(["spin", "--interface", "virtual", "--channel", channel, "--esc", "2", "--command", "-3000",
                       "--duration", "0.5"]) == 0
    spun = [r for r in list(peer.raw) if r.t > t0]
    assert spun and all(r.values[:2] == (0, 0) for r in spun)  # the other ESCs stay at zero
    assert sum(1 for r in spun if r.values[2] == -3000) >= 30  # 100 Hz for 0.5 s, some lost to load
    assert wait_until(lambda: peer.raw[-1].values == (0, 0, 0) and peer.arming[-1].values == 0
                      and peer.safety[-1].values == 0, 1.0)  # the peer thread takes the last frames in
    assert any(r.values == 255 for r in peer.safety if r.t > t0)  # safety off while it spun
    assert "stopped" in capsys.readouterr().out


def test_spin_refuses_an_esc_that_is_not_heard(esc_node, capsys):
    channel, peer = esc_node
    peer.silent.add(3)
    n = peer.raw_count
    assert tools.main(["spin", "--interface", "virtual", "--channel", channel, "--esc", "3", "--command", "1000",
                       "--duration", "0.5"]) == 1
    assert "ESC 3 is not heard" in capsys.readouterr().out
    assert peer.raw_count == n  # nothing sent


def test_spin_refuses_while_another_node_is_armed(esc_node, capsys):
    channel, _ = esc_node
    other = tools.Bench(can.Bus(interface="virtual", channel=channel), node_id=10)
    import threading

    stop = threading.Event()

    def armed_autopilot():
        from autopilot.links.can.dronecan import messages as m

        while not stop.is_set():
            other.send(m.ARMING_STATUS, m.encode_u8(255), 24)
            time.sleep(0.1)

    t = threading.Thread(target=armed_autopilot, daemon=True)
    t.start()
    try:
        assert tools.main(["spin", "--interface", "virtual", "--channel", channel, "--esc", "0", "--command", "1000",
                           "--duration", "0.5"]) == 1
        assert "node 10 is armed" in capsys.readouterr().out
    finally:
        stop.set()
        t.join()
        other.bus.shutdown()


def test_watch_prints_esc_status(esc_node, capsys):
    channel, _ = esc_node
    assert tools.main(["watch", "--interface", "virtual", "--channel", channel, "--duration", "0.5"]) == 0
    out = capsys.readouterr().out
    assert {f"esc  {i} node  20" for i in range(4)} <= {line[:15] for line in out.splitlines()}


def test_bad_arguments_exit_2(capsys):
    assert tools.main(["spin", "--interface", "virtual", "--channel", "x", "--esc", "0", "--command", "9000"]) == 2
    assert "--command" in capsys.readouterr().err
