"""The DroneCAN link in a second process against a ``dronecan`` node, on the hub and on a kernel vcan0.

On vcan0 (marked ``vcan``: ``python tools/kernel_can_run.py -- .venv/bin/python -m pytest -m vcan
tests/test_dronecan_vcan.py``) the peer is the ``dronecan`` package's own SocketCAN driver, with no
python-can on its side at all; on the hub it is python-can's socketcand client under
:class:`~autopilot.links.can.dronecan.peer.BusDriver`. Either way: every nav group is answered by a
RawCommand of the expected values, the link's NodeStatus arrives, the peer refuses no transfer, and
the link counts the peer's DroneCAN traffic as no nav rejection.
"""

from __future__ import annotations

import json
import subprocess
import sys

import can
import pytest

from autopilot.core.allocation import default_layout
from autopilot.links.can.dronecan.peer import FakeActuatorNodes
from autopilot.links.can.dronecan.profile import parse_profile
from autopilot.links.can.hub import start_hub_process
from autopilot.links.can.peer import reference_state, reference_thrusts
from autopilot.links.can.vehicle import CanNavPublisher
from tests.vcan_support import require_vcan

N_NAV = 60


@pytest.fixture(params=[pytest.param("hub", id="hub"), pytest.param("vcan", id="vcan", marks=pytest.mark.vcan)])
def route(request):
    if request.param == "vcan":
        require_vcan()
        import dronecan

        yield {"interface": "socketcan", "channel": "vcan0"}, dronecan.driver.socketcan.SocketCAN("vcan0")
        return
    from autopilot.links.can.dronecan.peer import BusDriver

    with start_hub_process() as hub:
        cfg = hub.bus_config("vcan0")
        yield cfg, BusDriver(can.Bus(interface="socketcand", channel="vcan0", host=cfg["host"], port=cfg["port"]))


def test_each_nav_group_is_answered_by_a_raw_command(route):
    bus_cfg, driver = route
    link = subprocess.Popen([sys.executable, "-m", "autopilot.links.can.peer", "autopilot", "--protocol", "dronecan",
                             "--bus", json.dumps(bus_cfg), "--stale-s", "10"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert link.stdout.readline().strip() == "ready"
        peer = FakeActuatorNodes(driver, 5)  # on the route's driver (native SocketCAN on vcan0)
        pub = CanNavPublisher(bus_cfg)
        profile = parse_profile(None, default_layout())
        try:
            for k in range(N_NAV):
                mark = peer.raw_count
                state = reference_state(k)
                pub.send_nav(k, k * 0.01, state)
                assert peer.wait_raw(mark, 2.0), f"nav {k}: no RawCommand"
                assert peer.raw[-1].values == tuple(profile.raw_command(reference_thrusts(k, state)))
                if k % 10 == 0:
                    peer.send_esc_status()
        finally:
            pub.close()
        out, _ = link.communicate("stop\n", timeout=30)
        stats = json.loads(out.strip().splitlines()[-1])["stats"]
        assert stats["rejected"] == 0 and stats["groups"] == N_NAV  # DroneCAN frames are not nav rejections
        assert peer.node_status[10], "no NodeStatus from the autopilot's node"
        assert peer.transfer_errors == 0
    finally:
        if link.poll() is None:
            link.kill()
            link.wait()
        driver.close()

