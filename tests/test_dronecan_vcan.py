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
import dronecan
import pytest
from dronecan import transport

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
        _send_damaged_transfers(driver)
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
        result = json.loads(out.strip().splitlines()[-1])
        stats = result["stats"]
        assert stats["rejected"] == 0 and stats["groups"] == N_NAV  # DroneCAN frames are not nav rejections
        rejected = result["dronecan_rejected"]  # the damaged transfers: counted, not taken in
        assert rejected["bad_crc"] == 1 and rejected["bad_toggle"] >= 1 and rejected["unknown_type"] >= 1
        assert result["escs_heard"] == [0, 1, 2, 3, 4]  # only the peer's good esc.Status (no index 17)
        assert peer.node_status[10], "no NodeStatus from the autopilot's node"
        assert peer.transfer_errors == 0
    finally:
        if link.poll() is None:
            link.kill()
            link.wait()
        driver.close()



def _send_damaged_transfers(driver) -> None:
    """esc.Status of ESC 17 with a bad CRC, then with a wrong toggle bit, and a type the link does not
    take (ArmingStatus from another node): the link must count all three and keep none."""
    status = dronecan.uavcan.equipment.esc.Status(esc_index=17, rpm=1000, voltage=12.0)
    frames = [(f.message_id, bytearray(f.bytes)) for f in
              transport.Transfer(transfer_id=1, source_node_id=30, payload=status, transfer_priority=20).to_frames()]
    bad_crc = [(fid, bytearray(d)) for fid, d in frames]
    bad_crc[0][1][0] ^= 0xFF
    bad_toggle = [(fid, bytearray(d)) for fid, d in frames]
    bad_toggle[1][1][-1] ^= 0x20
    other = transport.Transfer(transfer_id=0, source_node_id=30, transfer_priority=24,
                               payload=dronecan.uavcan.equipment.safety.ArmingStatus(status=255)).to_frames()
    for fid, data in bad_crc + bad_toggle + [(f.message_id, f.bytes) for f in other]:
        driver.send(fid, bytes(data), extended=True)
