"""The DroneCAN actuator profile: config keys, force -> ESC command, servo scaling, the actuator failsafe,
and the MAVLink ESC messages' layout checked against their MAVLink XML definition."""

from __future__ import annotations

import math

import pytest

from autopilot.core.allocation import default_layout
from autopilot.core.params import ConfigError
from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import FAULT_ACTUATOR, GroundInputs, Mode, Pilot, Request
from autopilot.links.can.dronecan import messages as m
from autopilot.links.can.dronecan.node import AutopilotNode
from autopilot.links.can.dronecan.profile import parse_profile

LAYOUT = default_layout()  # main ±12000 N, verticals ±2000 N, laterals ±4000 N


def _thr(**kw):
    return {"thrusters": [kw] + [{}] * (len(LAYOUT.thrusters) - 1)}


# --- config ------------------------------------------------------------------------------------------
def test_defaults_dbc_and_index_per_position():
    c = load_config()
    assert c.can["actuator_protocol"] == "dbc" and c.failsafe.actuator_fault == "surface"
    p = c.can["dronecan"]
    assert p.node_id == 10 and [e.esc_index for e in p.escs] == [0, 1, 2, 3, 4] and all(e.reversible for e in p.escs)


@pytest.mark.parametrize("overrides, key", [
    ({"can.actuator_protocol": "uavcan"}, "can.actuator_protocol"),
    ({"can.dronecan.node_id": 0}, "can.dronecan.node_id"),
    ({"can.dronecan.node_id": 126}, "can.dronecan.node_id"),
    ({"can.dronecan.node_name": "Org.Bad Name"}, "can.dronecan.node_name"),
    ({"can.dronecan.fin_rate_hz": 0}, "can.dronecan.fin_rate_hz"),
    ({"can.dronecan.esc_timeout_s": -1}, "can.dronecan.esc_timeout_s"),
    ({"can.dronecan.bogus": 1}, "can.dronecan.bogus"),
    ({"can.dronecan.thrusters": [{}]}, "can.dronecan.thrusters"),
    ({"can.dronecan.thrusters": [{"esc_index": 20}] + [{}] * 4}, "can.dronecan.thrusters[0].esc_index"),
    ({"can.dronecan.thrusters": [{"esc_index": 1}] + [{}] * 4}, "ESC index 1 given to two thrusters"),
    ({"can.dronecan.thrusters": [{"reversible": "yes"}] + [{}] * 4}, "can.dronecan.thrusters[0].reversible"),
    ({"can.dronecan.thrusters": [{"deadband_n": -1}] + [{}] * 4}, "can.dronecan.thrusters[0].deadband_n"),
    ({"can.dronecan.thrusters": [{"curve": [[0, 0]]}] + [{}] * 4}, "can.dronecan.thrusters[0].curve"),
    ({"can.dronecan.thrusters": [{"curve": [[0, 0], [0, 1]]}] + [{}] * 4}, "thrust must increase"),
    ({"can.dronecan.thrusters": [{"curve": [[0, 0], [10, 1.5]]}] + [{}] * 4}, "can.dronecan.thrusters[0].curve[1][1]"),
    ({"can.dronecan.thrusters": [{"curve": [[0, 0.5], [10, 0.2]]}] + [{}] * 4}, "must not decrease"),
    ({"can.dronecan.thrusters": [{"thrust": 1}] + [{}] * 4}, "can.dronecan.thrusters[0].thrust"),
    ({"failsafe.actuator_fault": "panic"}, "failsafe.actuator_fault"),
])
def test_bad_values_are_refused_naming_the_key(overrides, key):
    with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_config(overrides=overrides)


def test_print_config_keys_are_the_parsed_ones():
    c = load_config(overrides={"can.actuator_protocol": "dronecan", "can.dronecan.node_id": 42,
                               "can.dronecan.thrusters": [{"esc_index": 4}, {"esc_index": 3}, {}, {"esc_index": 1},
                                                          {"esc_index": 0}]})
    p = c.can["dronecan"]
    assert p.node_id == 42 and [e.esc_index for e in p.escs] == [4, 3, 2, 1, 0] and p.n_esc_slots == 5


# --- force -> command --------------------------------------------------------------------------------
def test_linear_default_curve_scales_to_8191_either_way():
    p = parse_profile(None, LAYOUT)
    main = p.escs[0]
    assert main.command(12000.0) == 8191 and main.command(-12000.0) == -8191 and main.command(0.0) == 0
    assert main.command(6000.0) == 4096 and main.command(1e9) == 8191  # saturates, never -8192
    assert main.command(math.nan) == 0 and main.command(math.inf) == 0
    assert p.raw_command([12000.0, 1000.0, -2000.0, 0.0, 4000.0]) == [8191, 4096, -8191, 0, 8191]


def test_one_way_esc_never_gets_a_negative_value_and_deadband_is_exact_zero():
    p = parse_profile(_thr(reversible=False, deadband_n=50.0, curve=[[0, 0.05], [12000, 1.0]]), LAYOUT)
    esc = p.escs[0]
    assert esc.command(-5000.0) == 0 and esc.command(49.9) == 0 and esc.command(-49.9) == 0
    assert esc.command(50.0) == round((0.05 + 0.95 * 50 / 12000) * 8191)  # beyond the deadband: the curve
    assert esc.command(12000.0) == 8191


def test_thrust_curve_table_is_interpolated_and_inverted():
    curve = [[-8000, -1.0], [-100, -0.1], [0, 0.0], [100, 0.1], [12000, 1.0]]
    esc = parse_profile(_thr(curve=curve), LAYOUT).escs[0]
    assert esc.command(50.0) == round(0.05 * 8191)
    assert esc.command(-4050.0) == round((-0.1 - 0.9 * 3950 / 7900) * 8191)
    for thrust in (-8000.0, -4050.0, 0.0, 50.0, 6000.0):  # a perfect ESC of this curve gives the force back
        assert esc.thrust(esc.command(thrust)) == pytest.approx(thrust, abs=8000 / 8191)


def test_esc_index_gaps_are_zero_and_disabled_is_all_zero():
    p = parse_profile({"thrusters": [{"esc_index": 7}, {"esc_index": 0}, {"esc_index": 2}, {"esc_index": 3},
                                     {"esc_index": 4}]}, LAYOUT)
    node = AutopilotNode(p, 100.0)
    assert p.raw_command([12000.0, 2000.0, 0.0, 0.0, 0.0]) == [8191, 0, 0, 0, 0, 0, 0, 8191]
    frames = node.raw_command_frames([12000.0, 2000.0, 0.0, 0.0, 0.0], enable=False)
    payload = b"".join(d[:-1] for _, d in frames)[2:]  # multi-frame: CRC first
    assert m.decode_raw_command(payload) == [0] * 8


# --- feedback and the failsafe -----------------------------------------------------------------------
def _esc_status_frames(esc_index, errors=0, source=20):
    from autopilot.links.can.dronecan.codec import message_id, transfer_frames

    payload = m.encode_esc_status(m.EscStatus(errors, 48.0, 1.0, 300.0, 100, 5, esc_index))
    return transfer_frames(message_id(20, m.ESC_STATUS[0], source), payload, 0, m.ESC_STATUS[1])


def test_node_reports_a_silent_esc_after_its_timeout_and_errors_beyond_the_limit():
    p = parse_profile({"esc_timeout_s": 0.2, "esc_max_errors": 2}, LAYOUT)
    node = AutopilotNode(p, 100.0)
    node.clock(1000.0)  # the daemon's time [s]; ages count from here
    assert node.actuator_fault() is None  # nothing heard yet, but not for 0.2 s
    node.clock(1000.25)
    assert node.actuator_fault() == "ESC 0 (main) never heard"
    for k in range(10):
        node.clock(1000.3 + 0.01 * k)
        for i in range(5):
            for fid, data in _esc_status_frames(i, errors=7):
                node.feed(fid, data)
    assert node.actuator_fault() is None  # last heard at 1000.39
    node.clock(1000.58)
    assert node.actuator_fault() is None  # 0.19 s: within the timeout
    for i in (0, 1, 2, 4):  # ESC 3 stays silent
        for fid, data in _esc_status_frames(i, errors=7):
            node.feed(fid, data)
    node.clock(1000.6)
    assert node.actuator_fault() == "ESC 3 (bow_lateral) silent 0.21 s"
    assert [e.online for e in node.actuator_telemetry().escs] == [True, True, True, False, True]
    node = AutopilotNode(p, 100.0)
    for errors in (7, 9, 10):  # first seen 7: 3 new errors > 2
        for i in range(5):
            for fid, data in _esc_status_frames(i, errors=errors if i == 1 else 0):
                node.feed(fid, data)
    assert node.actuator_fault() == "ESC 1 (bow_vertical) 3 errors"
    assert node.actuator_telemetry().escs[1].fault


def test_an_esc_node_reporting_error_health_is_a_fault():
    from autopilot.links.can.dronecan.codec import message_id, transfer_frames

    node = AutopilotNode(parse_profile(None, LAYOUT), 100.0)

    def node_status(health, source):
        payload = m.encode_node_status(m.NodeStatus(10, health, m.MODE_OPERATIONAL))
        for fid, data in transfer_frames(message_id(31, m.NODE_STATUS[0], source), payload, 0, m.NODE_STATUS[1]):
            node.feed(fid, data)

    for i in range(5):
        for fid, data in _esc_status_frames(i, source=20 if i < 3 else 21):
            node.feed(fid, data)
    node_status(m.HEALTH_WARNING, 20)
    node_status(m.HEALTH_OK, 21)
    assert node.actuator_fault() is None  # a warning is not a fault
    node_status(m.HEALTH_CRITICAL, 21)
    assert node.actuator_fault() == "ESC 3 (bow_lateral) node 21 health CRITICAL"


def test_actuator_fault_trips_the_configured_failsafe_and_names_the_esc():
    cfg = load_config(overrides={"failsafe.actuator_fault": "zero"})
    pilot = Pilot(cfg)
    state = (0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    pilot.tick(0.0, state, 0.0, GroundInputs(), [Request("arm")])
    out = pilot.tick(0.01, state, 0.0, GroundInputs())
    assert out.mode == Mode.HOLD and any(out.thrusts)
    out = pilot.tick(0.02, state, 0.0, GroundInputs(actuator_fault="ESC 2 (stern_vertical) silent 0.51 s"))
    assert out.mode == Mode.FAILSAFE and out.failsafe == "actuator_fault" and out.faults & FAULT_ACTUATOR
    assert not any(out.thrusts)  # zeroed in the tick that saw the fault
    assert "actuator fault: ESC 2 (stern_vertical) silent 0.51 s" in out.events


# --- MAVLink ESC_INFO / ESC_STATUS match their XML definition -----------------------------------------
ESC_XML = """<?xml version="1.0"?>
<mavlink><version>3</version><dialect>0</dialect><messages>
<message id="290" name="ESC_INFO"><description>ESC information</description>
<field type="uint8_t" name="index" instance="true">first ESC</field>
<field type="uint64_t" name="time_usec" units="us">t</field>
<field type="uint16_t" name="counter">packets</field>
<field type="uint8_t" name="count">ESCs</field>
<field type="uint8_t" name="connection_type" enum="ESC_CONNECTION_TYPE">type</field>
<field type="uint8_t" name="info" display="bitmask">online</field>
<field type="uint16_t[4]" name="failure_flags" enum="ESC_FAILURE_FLAGS" display="bitmask">flags</field>
<field type="uint32_t[4]" name="error_count">errors</field>
<field type="int16_t[4]" name="temperature" units="cdegC" invalid="[INT16_MAX]">temperature</field>
</message>
<message id="291" name="ESC_STATUS"><description>ESC status</description>
<field type="uint8_t" name="index" instance="true">first ESC</field>
<field type="uint64_t" name="time_usec" units="us">t</field>
<field type="int32_t[4]" name="rpm" units="rpm">rpm</field>
<field type="float[4]" name="voltage" units="V">V</field>
<field type="float[4]" name="current" units="A">A</field>
</message></messages></mavlink>
"""


def test_mavlink_esc_messages_match_the_xml(tmp_path):
    from pymavlink.generator import mavparse

    from autopilot.links.mavlink import esc

    (tmp_path / "esc.xml").write_text(ESC_XML)
    xml = mavparse.MAVXML(str(tmp_path / "esc.xml"), "2.0")
    for msg, cls in zip(xml.message, (esc.EscInfoMessage, esc.EscStatusMessage)):
        assert (msg.id, msg.name, msg.crc_extra) == (cls.id, cls.msgname, cls.crc_extra)
        assert [f.name for f in msg.ordered_fields] == cls.ordered_fieldnames
        assert msg.wire_length == cls.unpacker.size
        assert [f.name for f in msg.fields] == cls.fieldnames


def test_esc_messages_round_trip_through_pymavlink():
    from autopilot.links.can.dronecan.node import EscTelemetry
    from autopilot.links.mavlink import esc
    from mission.mavlink2 import mavlink

    escs = [EscTelemetry(i, i != 3, 100 * i - 200, 48.0, 1.5 * i, 300.0 if i else math.nan, i, 9, i == 4)
            for i in range(5)]
    sender, receiver = mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 255, 0)
    got = [receiver.decode(bytearray(msg.pack(sender))) for msg in
           esc.esc_status_messages(escs, 1) + esc.esc_info_messages(escs, 1)]
    st0, st1, in0, in1 = got
    assert (st0.index, list(st0.rpm), st1.index, list(st1.rpm)) == (0, [-200, -100, 0, 100], 4, [200, 0, 0, 0])
    assert list(st0.current) == [0.0, 1.5, 3.0, 4.5]
    assert (in0.count, in0.info, in1.info) == (5, 0b0111, 0b0001)
    assert list(in0.temperature) == [32767, 2685, 2685, 2685] and list(in1.failure_flags) == [64, 0, 0, 0]


def test_auv_autopilot_can_protocol_flag_sets_the_key():
    from autopilot.daemon import cli

    args = cli.build_parser().parse_args(["--can-protocol", "dronecan"])
    overrides = {key: getattr(args, flag) for flag, key in cli.FLAG_KEYS.items()}
    assert load_config(None, overrides).can["actuator_protocol"] == "dronecan"
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["--can-protocol", "uavcan"])


def test_arming_is_refused_while_an_actuator_is_faulty():
    pilot = Pilot(load_config())
    state = (0.0,) * 10
    out = pilot.tick(0.0, state, 0.0, GroundInputs(actuator_fault="ESC 0 (main) never heard"), [Request("arm")])
    assert not out.armed and out.mode == Mode.IDLE
    assert "arm refused: actuator fault: ESC 0 (main) never heard" in out.events
    assert pilot.tick(0.01, state, 0.0, GroundInputs(), [Request("arm")]).armed


def test_another_node_with_our_id_is_reported_once(caplog):
    import can

    from autopilot.links.can.dronecan.codec import message_id, transfer_frames
    from autopilot.links.can.dronecan.link import DroneCanVehicleLink

    a, b = can.Bus(interface="virtual", channel="dc-conflict"), can.Bus(interface="virtual", channel="dc-conflict")
    link = DroneCanVehicleLink(bus=a, profile=parse_profile(None, LAYOUT), rate_hz=100.0)
    try:
        payload = m.encode_node_status(m.NodeStatus(3))
        for k in range(3):
            for fid, data in transfer_frames(message_id(31, m.NODE_STATUS[0], 10), payload, k, m.NODE_STATUS[1]):
                b.send(can.Message(arbitration_id=fid, data=data, is_extended_id=True))
        with caplog.at_level("ERROR", logger="autopilot"):
            link.poll(0.0)
            link.poll(0.01)
        assert link.node.id_conflicts == 3 and 10 not in link.node.feedback.nodes
        assert [r.getMessage() for r in caplog.records].count(
            "another DroneCAN node sends with node ID 10 (can.dronecan.node_id): give one of them another ID") == 1
    finally:
        link.close()
        b.shutdown()
