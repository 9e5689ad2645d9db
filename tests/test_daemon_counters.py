"""Counters never wrap silently: a count reported over CAN saturates at its field's maximum."""

import time

import pytest

from autopilot.links.can.faults import corrupt_checksum
from autopilot.links.can.hub import start_hub_process
from autopilot.links.can.link import CanVehicleLink
from autopilot.links.can.vehicle import CanNavPublisher


@pytest.fixture
def bus():
    with start_hub_process() as hub:
        link = CanVehicleLink(hub.bus_config())
        pub = CanNavPublisher(hub.bus_config())
        try:
            yield link, pub
        finally:
            pub.close()
            link.close()


def test_500_rejected_groups_are_reported_as_at_least_255_not_244(bus):
    link, pub = bus
    state = (0.0,) * 10
    for tick in range(500):
        pub.send_frames(corrupt_checksum(pub.nav_frames(tick, tick * 0.01, state)))
        if tick % 50 == 49:
            time.sleep(0.05)
            link.poll(time.monotonic())
    end = time.monotonic() + 5.0
    while link.stats.bad_checksum < 500 and time.monotonic() < end:
        time.sleep(0.02)
        link.poll(time.monotonic())
    assert link.stats.bad_checksum == 500  # the daemon's own count is exact
    link.send_status(mode="IDLE", armed=False, overruns=5000)
    end = time.monotonic() + 5.0
    status = None
    while status is None and time.monotonic() < end:
        pub.poll()
        status = pub.latest_status()
        time.sleep(0.01)
    assert status is not None
    assert status.rejections["checksum"] == 255  # saturated: "255 or more", never 500 % 256 = 244
    assert status.overruns == 4095              # 12 bits, saturated too
