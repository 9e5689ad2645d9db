"""The autopilot's DroneCAN codec against the ``dronecan`` package, byte for byte, both directions.

``dronecan`` builds its types from the DSDL files it ships, so it is an independent implementation;
the fixed vectors (from the shared DroneCAN reference's appendix, made with dronecan 1.0.27) pin both
against a silent change of either.
"""

from __future__ import annotations

import math
import random

import dronecan
import pytest
from dronecan import transport

from autopilot.links.can.dronecan import codec as c
from autopilot.links.can.dronecan import messages as m
from autopilot.links.can.dronecan.node import AutopilotNode
from autopilot.links.can.dronecan.profile import parse_profile
from autopilot.core.allocation import default_layout

E = dronecan.uavcan.equipment


def dc_frames(payload, source=10, tid=3, priority=20, **kw):
    t = transport.Transfer(transfer_id=tid, source_node_id=source, payload=payload, transfer_priority=priority, **kw)
    return [(f.message_id, bytes(f.bytes)) for f in t.to_frames()]


def dc_decode(frames):
    t = transport.Transfer()
    t.from_frames([transport.Frame(fid, data) for fid, data in frames])
    return t.payload


def ours(kind, payload: bytes, priority, source=10, tid=3):
    return c.transfer_frames(c.message_id(priority, kind[0], source), payload, tid, kind[1])


def hexframes(frames):
    return [(hex(i), d.hex(" ")) for i, d in frames]


# --- fixed vectors -----------------------------------------------------------------------------------
GOLDEN = [
    (ours(m.RAW_COMMAND, m.encode_raw_command([8191]), 7), [(0x0704060A, "ff 7c c3")]),
    (ours(m.RAW_COMMAND, m.encode_raw_command([8191] * 4), 7), [(0x0704060A, "ff 7f fd ff f7 ff df c3")]),
    (ours(m.RAW_COMMAND, m.encode_raw_command([8191] * 5), 7),
     [(0x0704060A, "41 ec ff 7f fd ff f7 83"), (0x0704060A, "ff df ff 7c 63")]),
    (ours(m.RAW_COMMAND, m.encode_raw_command([-8191, 0, 4095, 8191, -1]), 7),
     [(0x0704060A, "b0 53 01 80 00 0f f3 83"), (0x0704060A, "ff df ff fc 63")]),
    (ours(m.RAW_COMMAND, m.encode_raw_command([8191] * 8), 7),
     [(0x0704060A, "cf 6c ff 7f fd ff f7 83"), (0x0704060A, "ff df ff 7f fd ff f7 23"), (0x0704060A, "ff df 43")]),
    (ours(m.ARRAY_COMMAND, m.encode_array_command([(1, 1, 0.1), (2, 1, 0.2)]), 8),
     [(0x0803F20A, "2e 92 01 01 66 2e 02 83"), (0x0803F20A, "01 66 32 63")]),
    (ours(m.NODE_STATUS, m.encode_node_status(m.NodeStatus(5)), 31), [(0x1F01550A, "05 00 00 00 00 00 00 c3")]),
    (ours(m.ARMING_STATUS, m.encode_u8(255), 24), [(0x18044C0A, "ff c3")]),
    (ours(m.ESC_STATUS, m.encode_esc_status(m.EscStatus(0, 16.0, 1.5, 300.0, 1200, 10, 2)), 20),
     [(0x14040A0A, "d1 11 00 00 00 00 00 83"), (0x14040A0A, "4c 00 3e b0 5c b0 04 23"), (0x14040A0A, "05 08 43")]),
    (ours(m.ACTUATOR_STATUS, m.encode_actuator_status(m.ActuatorStatus(1, 0.1)), 20),
     [(0x1403F30A, "de 4e 01 66 2e ff 7f 83"), (0x1403F30A, "ff 7f 7f 63")]),
    (c.transfer_frames(c.service_id(30, 1, True, 10, 42), b"", 0, m.GET_NODE_INFO[1]), [(0x1E018AAA, "c0")]),
]


@pytest.mark.parametrize("frames,expected", GOLDEN)
def test_fixed_vectors(frames, expected):
    assert hexframes(frames) == [(hex(i), d) for i, d in expected]


def test_crc_check_value():
    assert c.crc16(b"123456789") == 0x29B1


# --- random agreement --------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(40))
def test_raw_command_agrees(seed):
    rng = random.Random(seed)
    n = rng.choice([0, 1, 4, 5, 6, 8, 20, rng.randint(0, 20)])
    cmd = [rng.randint(-8192, 8191) for _ in range(n)]
    prio, tid, src = rng.randint(0, 31), rng.randint(0, 31), rng.randint(1, 127)
    frames = ours(m.RAW_COMMAND, m.encode_raw_command(cmd), prio, src, tid)
    assert frames == dc_frames(E.esc.RawCommand(cmd=cmd), src, tid, prio)
    assert [int(v) for v in dc_decode(frames).cmd] == cmd


def test_raw_command_saturates_as_dronecan():
    assert m.decode_raw_command(m.encode_raw_command([9000, -9000])) == [8191, -8192]
    assert ours(m.RAW_COMMAND, m.encode_raw_command([9000]), 7) == dc_frames(E.esc.RawCommand(cmd=[9000]), priority=7)


@pytest.mark.parametrize("seed", range(20))
def test_array_command_agrees(seed):
    rng = random.Random(seed)
    cmds = [(rng.randint(0, 255), rng.randint(0, 4), rng.uniform(-2000, 2000)) for _ in range(rng.randint(0, 15))]
    ours_frames = ours(m.ARRAY_COMMAND, m.encode_array_command(cmds), 8)
    theirs = E.actuator.ArrayCommand(commands=[E.actuator.Command(actuator_id=a, command_type=t, command_value=v)
                                               for a, t, v in cmds])
    assert ours_frames == dc_frames(theirs, priority=8)
    decoded = dc_decode(ours_frames).commands
    assert [(x.actuator_id, x.command_type) for x in decoded] == [(a, t) for a, t, _ in cmds]
    # float16 both ways: the same half-precision value
    assert [float(x.command_value) for x in decoded] == [v for _, _, v in m.decode_array_command(
        _payload(ours_frames))]


def _payload(frames):
    """The payload of our own ArrayCommand frames, through our reassembler."""
    return _receive(m.ARRAY_COMMAND, frames)[0]


def _receive(kind, frames):
    r = c.Reassembler({(kind[0], False): kind[1]})
    out = None
    for fid, data in frames:
        out = r.feed(fid, data, 0.0) or out
    return out[1], r


@pytest.mark.parametrize("seed", range(20))
def test_esc_status_decodes_dronecans(seed):
    rng = random.Random(seed)
    values = dict(error_count=rng.randint(0, 2 ** 32 - 1), voltage=rng.choice([rng.uniform(0, 60), math.nan]),
                  current=rng.uniform(-50, 50), temperature=rng.uniform(250, 400), rpm=rng.randint(-131072, 131071),
                  power_rating_pct=rng.randint(0, 127), esc_index=rng.randint(0, 31))
    frames = dc_frames(E.esc.Status(**values), rng.randint(1, 127), rng.randint(0, 31), rng.randint(0, 31))
    payload, _ = _receive(m.ESC_STATUS, frames)
    s = m.decode_esc_status(payload)
    assert (s.error_count, s.rpm, s.power_rating_pct, s.esc_index) == (
        values["error_count"], values["rpm"], values["power_rating_pct"], values["esc_index"])
    for ours_v, key in ((s.voltage_v, "voltage"), (s.current_a, "current"), (s.temperature_k, "temperature")):
        assert (math.isnan(ours_v) and math.isnan(values[key])) or ours_v == pytest.approx(values[key], rel=1e-3)
    assert m.encode_esc_status(s) == payload  # and back to the same bytes


def test_actuator_status_decodes_dronecans():
    msg = dronecan.uavcan.equipment.actuator.Status(actuator_id=3, position=-0.25, force=12.5, speed=float("nan"),
                                                    power_rating_pct=127)
    payload, _ = _receive(m.ACTUATOR_STATUS, dc_frames(msg))
    s = m.decode_actuator_status(payload)
    assert (s.actuator_id, s.position, s.force, s.power_rating_pct) == (3, -0.25, 12.5, 127) and math.isnan(s.speed)


def test_node_status_and_node_info_agree():
    status = m.NodeStatus(123456, m.HEALTH_WARNING, m.MODE_OPERATIONAL, 0, 0xBEEF)
    theirs = dronecan.uavcan.protocol.NodeStatus(uptime_sec=123456, health=1, mode=0, sub_mode=0,
                                                 vendor_specific_status_code=0xBEEF)
    assert ours(m.NODE_STATUS, m.encode_node_status(status), 31) == dc_frames(theirs, priority=31)
    info = m.NodeInfo(status, "org.auv.autopilot", bytes(range(16)), (0, 1))
    resp = dronecan.uavcan.protocol.GetNodeInfo.Response()
    resp.status = theirs
    resp.name = "org.auv.autopilot"
    resp.software_version.minor = 1
    resp.hardware_version.unique_id = bytes(range(16))
    can_id = c.service_id(30, 1, False, 42, 10)
    mine = c.transfer_frames(can_id, m.encode_node_info(info), 5, m.GET_NODE_INFO[1])
    assert mine == dc_frames(resp, 10, 5, 30, dest_node_id=42, service_not_message=True, request_not_response=False)
    assert m.decode_node_info(m.encode_node_info(info)) == info


def test_safety_state_agrees():
    msg = dronecan.ardupilot.indication.SafetyState(status=255)
    assert ours(m.SAFETY_STATE, m.encode_u8(255), 24) == dc_frames(msg, priority=24)


# --- what the node sends: layout, transfer-ID wrap -------------------------------------------------
@pytest.mark.parametrize("n_escs", [5, 6])
def test_node_raw_commands_wrap_transfer_id(n_escs):
    """40 RawCommands of 5 and 6 ESCs (two frames each): TIDs 0..31, 0..7, each decoded by dronecan."""
    layout = default_layout()
    if n_escs == 6:
        from dataclasses import replace

        layout = replace(layout, thrusters=layout.thrusters + (replace(layout.thrusters[1], name="extra"),))
    node = AutopilotNode(parse_profile(None, layout), 100.0)
    tids = []
    for k in range(40):
        thrusts = [t.max_thrust * ((k % 7) - 3) / 3 for t in layout.thrusters]
        frames = node.raw_command_frames(thrusts)
        assert len(frames) == 2 and all(f[0] == 0x0704060A for f in frames)
        tids.append(frames[0][1][-1] & 31)
        assert [int(v) for v in dc_decode(frames).cmd] == node.profile.raw_command(thrusts)
    assert tids == [k % 32 for k in range(40)]


def test_four_fins_array_command_is_three_frames():
    from autopilot.core.allocation import ActuatorLayout

    layout = ActuatorLayout.from_dict({"thrusters": [t.to_dict() for t in default_layout().thrusters], "fins": [
        {"name": f"fin{j}", "position": [-2.0, 0, 0], "lift_direction": [0, 0, 1], "lift_coefficient": 10.0,
         "max_angle": 0.4} for j in range(4)]}, "actuators")
    node = AutopilotNode(parse_profile(None, layout), 100.0)
    frames = node.array_command_frames([0.4, -0.2, 0.1, 1.0])
    assert len(frames) == 3
    got = [(x.actuator_id, x.command_type, float(x.command_value)) for x in dc_decode(frames).commands]
    assert got == [(1, 0, 1.0), (2, 0, -0.5), (3, 0, 0.25), (4, 0, 1.0)]


# --- reassembly rejects what dronecan rejects --------------------------------------------------------
def _two_frames():
    return dc_frames(E.esc.Status(error_count=1, voltage=12.0, current=1.0, temperature=300.0, rpm=5, esc_index=1))


def test_reassembler_takes_interleaved_transfers_of_two_sources():
    a = dc_frames(E.esc.Status(esc_index=1, rpm=11), source=21)
    b = dc_frames(E.esc.Status(esc_index=2, rpm=22), source=22)
    r = c.Reassembler({(m.ESC_STATUS[0], False): m.ESC_STATUS[1]})
    done = [r.feed(fid, data, 0.0) for pair in zip(a, b) for fid, data in pair]
    got = sorted((meta.source, m.decode_esc_status(p).rpm) for meta, p in filter(None, done))
    assert got == [(21, 11), (22, 22)] and sum(r.rejected.values()) == 0


@pytest.mark.parametrize("damage,reason", [
    (lambda f: [(f[0][0], bytes([f[0][1][0] ^ 1]) + f[0][1][1:])] + f[1:], "bad_crc"),
    (lambda f: [f[0], (f[1][0], f[1][1][:-1] + bytes([f[1][1][-1] ^ c.TOGGLE]))] + f[2:], "bad_toggle"),
    (lambda f: [f[0], (f[1][0], f[1][1][:-1] + bytes([(f[1][1][-1] & ~31) | ((f[1][1][-1] + 1) & 31)]))] + f[2:],
     "bad_transfer_id"),
    (lambda f: f[1:], "no_start"),
])
def test_reassembler_rejects_and_counts(damage, reason):
    frames = damage(_two_frames())
    r = c.Reassembler({(m.ESC_STATUS[0], False): m.ESC_STATUS[1]})
    assert all(r.feed(fid, data, 0.0) is None for fid, data in frames)
    assert r.rejected[reason] >= 1 and r.transfers == 0
    if reason != "no_start":
        with pytest.raises(transport.TransferError):
            dc_decode(frames)
    good = _two_frames()  # a good transfer after the damage still comes through
    assert [r.feed(fid, data, 0.0) for fid, data in good][-1] is not None


def test_missing_last_frame_is_dropped_after_the_transfer_timeout():
    frames = _two_frames()
    r = c.Reassembler({(m.ESC_STATUS[0], False): m.ESC_STATUS[1]})
    for fid, data in frames[:-1]:
        assert r.feed(fid, data, 0.0) is None
    assert r.feed(frames[-1][0], frames[-1][1], c.TRANSFER_TIMEOUT_S + 1.0) is None
    assert r.rejected["timeout"] == 1


def test_unknown_types_are_counted_not_decoded():
    r = c.Reassembler({})
    assert r.feed(*dc_frames(E.safety.ArmingStatus(status=255))[0], 0.0) is None
    assert r.rejected["unknown_type"] == 1


def test_short_payload_is_a_decode_error():
    with pytest.raises(c.DecodeError):
        m.decode_esc_status(b"\x00\x01")


def test_a_transfer_cut_short_by_the_next_one_is_counted_incomplete():
    first = dc_frames(E.esc.Status(esc_index=1, rpm=11), tid=4)
    second = dc_frames(E.esc.Status(esc_index=1, rpm=12), tid=5)
    r = c.Reassembler({(m.ESC_STATUS[0], False): m.ESC_STATUS[1]})
    assert r.feed(*first[0], 0.0) is None
    done = [r.feed(fid, data, 0.0) for fid, data in second]
    assert m.decode_esc_status(done[-1][1]).rpm == 12 and r.rejected["incomplete"] == 1
