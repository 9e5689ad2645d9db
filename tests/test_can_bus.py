"""Bus configuration, bus logging formats, transmit errors."""

from __future__ import annotations

import math
import uuid

import can
import pytest

from autopilot.core.params import ConfigError
from autopilot.links.can import protocol as P
from autopilot.links.can.bus import open_bus, validate_bus_config
from autopilot.links.can.buslog import BusLogger, run_log_path
from autopilot.links.can.link import CanVehicleLink
from autopilot.links.can.peer import reference_state
from autopilot.links.can.vehicle import CanNavPublisher


@pytest.mark.parametrize("cfg, key", [
    ({"channel": "vcan0"}, "can.interface"),
    ({"interface": "socketcan"}, "can.channel"),
    ({"interface": "socketcan", "channel": "vcan0", "bitrate": -5}, "can.bitrate"),
    ({"interface": "socketcan", "channel": "vcan0", "bitrate": True}, "can.bitrate"),
    ({"interface": "socketcan", "channel": "vcan0", "fd": "yes"}, "can.fd"),
    ({"interface": "socketcand", "channel": "vcan0", "host": "127.0.0.1"}, "can.port"),
    ({"interface": "socketcand", "channel": "vcan0", "host": "127.0.0.1", "port": 70000}, "can.port"),
    ({"interface": "socketcan", "channel": "vcan0", "colour": 1}, "can.colour"),
    ({"interface": "socketcan", "channel": "vcan0", "options": [1]}, "can.options"),
    ({"interface": "socketcan", "channel": "vcan0", "receive_buffer_bytes": -1}, "can.receive_buffer_bytes"),
])
def test_bus_config_errors_name_the_key(cfg, key):
    with pytest.raises(ConfigError) as exc:
        validate_bus_config(cfg)
    assert str(exc.value).startswith(key)


def test_bus_config_normalised_and_any_python_can_backend_opens():
    cfg = validate_bus_config({"interface": "virtual", "channel": "x", "bitrate": 500000})
    assert cfg["fd"] is False and cfg["bitrate"] == 500000 and cfg["options"] == {}
    assert validate_bus_config(cfg) == cfg  # idempotent: a validated config can be validated again
    bus = open_bus({"interface": "virtual", "channel": f"c-{uuid.uuid4().hex}"}, can_filters=[{"can_id": 0x100,
                                                                                                "can_mask": 0x7F0}])
    try:
        assert bus.filters == [{"can_id": 0x100, "can_mask": 0x7F0}]
    finally:
        bus.shutdown()


@pytest.mark.parametrize("fmt", ["log", "asc", "blf"])
def test_link_and_publisher_log_every_frame_in_standard_formats(tmp_path, fmt):
    ch = f"c-{uuid.uuid4().hex}"
    link = CanVehicleLink(bus=can.Bus(interface="virtual", channel=ch), log_path=run_log_path(tmp_path, "ap", fmt))
    pub = CanNavPublisher(bus=can.Bus(interface="virtual", channel=ch), log_path=tmp_path / f"bridge.{fmt}")
    for k in range(5):
        pub.send_nav(k, k * 0.1, reference_state(k))
        link.poll(k * 0.1)
        link.send_commands(k, [float(k)] * 5)
        assert pub.receive_commands(k, 1.0) is not None
    link.send_status(mode="IDLE", armed=False)
    link.close()
    pub.close()
    ap = list(can.LogReader(str(tmp_path / f"ap.{fmt}")))
    br = list(can.LogReader(str(tmp_path / f"bridge.{fmt}")))
    assert len(ap) == 5 * 7 + 5 * 4 + 3 and len(br) == 5 * 7 + 5 * 4
    nav_ids = set(P.codec("nav").ids)
    assert all(m.is_rx == (m.arbitration_id in nav_ids) for m in ap)
    assert all(m.is_rx != (m.arbitration_id in nav_ids) for m in br)
    # the capture decodes with the DBC (what any CAN tool does with it)
    import cantools
    db = cantools.database.load_file(str(P.DBC_PATH))
    ticks = [db.decode_message(m.arbitration_id, bytes(m.data))["Tick"] for m in br if m.arbitration_id == 0x80]
    assert ticks == list(range(5))


def test_run_log_path_refuses_unknown_formats(tmp_path):
    with pytest.raises(ValueError):
        run_log_path(tmp_path, "x", "pcap")
    with pytest.raises(ValueError):
        BusLogger(tmp_path / "x.txt")


class _RefusingBus(can.BusABC):
    def __init__(self):
        super().__init__(channel="refuse")

    def send(self, msg, timeout=None):
        raise can.CanOperationError("No buffer space available")

    def _recv_internal(self, timeout):
        return None, False


def test_transmit_errors_are_counted_not_raised_and_non_finite_commands_are_refused():
    link = CanVehicleLink(bus=_RefusingBus())
    try:
        assert link.send_commands(1, [1.0]) is False
        assert link.send_status(mode="IDLE", armed=False) is False
        assert link.stats.tx_errors == 2
        with pytest.raises(P.EncodeError):
            link.send_commands(1, [math.nan])
        with pytest.raises(P.EncodeError):
            link.send_commands(1, [1e6])  # beyond the DBC's +-30 kN
    finally:
        link.close()
