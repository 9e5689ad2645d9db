"""The DBC-defined wire format: structure of the DBC, CRC, encode/decode round trips."""

from __future__ import annotations

import math

import cantools
import pytest
from hypothesis import given, settings, strategies as st

from autopilot.links.can import protocol as P
from autopilot.links.can.validation import GroupReceiver

GROUPS = ("nav", "cmd", "status")


def test_dbc_loads_with_plain_cantools_and_every_frame_is_classic_8_bytes():
    db = cantools.database.load_file(str(P.DBC_PATH))  # what any CAN tool would do
    names = {m.name for m in db.messages}
    assert names == {n for g in P.GROUP_FRAMES.values() for n in g}
    for m in db.messages:
        assert m.length == 8 and not m.is_extended_frame and not m.is_fd
        assert m.comment, f"{m.name} has no CM_ comment"
        sig = {s.name: s for s in m.signals}
        assert (sig["Counter"].start, sig["Counter"].length) == (52, 4)
        assert (sig["CRC"].start, sig["CRC"].length) == (56, 8)
        for s in m.signals:
            if s.name not in ("Counter", "CRC"):
                assert s.start + s.length <= 52, f"{m.name}.{s.name} overlaps the counter"
                assert s.byte_order == "little_endian"
        # identifiers sit in their group's filter range
    for g, (base, mask) in P.GROUP_FILTERS.items():
        for n in P.GROUP_FRAMES[g]:
            assert db.get_message_by_name(n).frame_id & mask == base


def test_every_scaled_signal_is_commented_and_resolutions_are_what_a_vehicle_needs():
    db = cantools.database.load_file(str(P.DBC_PATH))
    for m in db.messages:
        for s in m.signals:
            if s.unit:
                assert s.comment, f"{m.name}.{s.name}: the resolution/range choice must be explained"
    nav = P.codec("nav").signals
    assert nav["X"].scale == 0.001 and nav["X"].maximum >= 1000e3  # mm over more than 1000 km
    assert nav["Z"].scale == 0.001 and nav["Z"].maximum >= 6000  # mm over full survey depth
    assert nav["Psi"].maximum > 100 * math.pi  # multi-turn heading, not wrapped
    assert nav["TimeOfValidity"].scale == 1e-6 and nav["TimeOfValidity"].maximum > 30 * 86400
    assert P.codec("cmd").signals["Thrust0"].maximum >= 12000


def test_crc8_j1850_check_value_and_id_binding():
    assert P.crc8_j1850(b"123456789") == 0x4B  # the published check value of CRC-8/SAE-J1850
    data = bytes(range(8))
    assert P.frame_crc(0x100, data) != P.frame_crc(0x101, data)


def _values_strategy(group: str):
    c = P.codec(group)
    parts = {}
    for name, s in c.signals.items():
        if s.physical:
            parts[name] = st.floats(min_value=s.minimum, max_value=s.maximum, allow_nan=False)
        else:
            parts[name] = st.integers(min_value=int(s.minimum), max_value=int(s.maximum))
    return st.fixed_dictionaries(parts)


def _roundtrip(group: str, values: dict, counter: int) -> dict:
    c = P.codec(group)
    rx = GroupReceiver(c)
    out = None
    for fid, data in c.encode(values, counter):
        assert len(data) == 8 and data[7] == P.frame_crc(fid, data)
        out = rx.feed(fid, data)
    assert out is not None, rx.stats.as_dict()
    assert out["_counter"] == counter
    return out


@pytest.mark.parametrize("group", GROUPS)
@settings(max_examples=300, deadline=None)
@given(data=st.data(), counter=st.integers(0, 15))
def test_group_roundtrip_over_the_full_range_of_every_signal(group, data, counter):
    values = data.draw(_values_strategy(group))
    out = _roundtrip(group, values, counter)
    for name, s in P.codec(group).signals.items():
        if s.physical:
            # half a step, plus the float's own representation error of values near 1e7 (a few ulps:
            # hypothesis found 8796093.8460895, a half step, off by 1e-9 more than half a step)
            slack = 1e-12 + 8 * math.ulp(max(abs(out[name]), abs(values[name])))
            assert abs(out[name] - values[name]) <= 0.5 * s.scale * (1 + 1e-9) + slack, name
            assert s.minimum - 0.5 * s.scale <= out[name] <= s.maximum + 0.5 * s.scale
        else:
            assert out[name] == values[name], name


@pytest.mark.parametrize("group", GROUPS)
def test_extremes_of_every_signal_roundtrip_exactly_on_the_grid(group):
    c = P.codec(group)
    for which in ("minimum", "maximum"):
        values = {}
        for name, s in c.signals.items():
            values[name] = getattr(s, which) if s.physical else int(getattr(s, which))
        out = _roundtrip(group, values, 3)
        for name, s in c.signals.items():
            assert abs(out[name] - values[name]) <= 0.5 * s.scale + 1e-12, (which, name)


def test_nav_state_roundtrip_matches_state_layout():
    from autopilot.core.params import STATE_NAMES
    assert [n.lower() for n in P.NAV_STATE_SIGNALS] == list(STATE_NAMES)
    state = (1234567.891, -2.5, 5999.999, -1.2, 640.0, 3.2, -0.4, 0.05, -0.3, 4.9)
    out = _roundtrip("nav", P.nav_values(42, 12345.678901, state), 9)
    assert out["Tick"] == 42 and abs(out["TimeOfValidity"] - 12345.678901) < 1e-9
    assert out["X"] == 1234567.891 and out["Psi"] == 640.0


@pytest.mark.parametrize("bad", [math.inf, -math.inf, 1e9])
def test_encoder_refuses_values_it_cannot_represent(bad):
    values = P.nav_values(1, 0.0, [0.0] * 10)
    values["U"] = bad
    with pytest.raises(P.EncodeError, match="U"):
        P.codec("nav").encode(values, 0)


def test_encoder_refuses_missing_signals_and_too_many_actuators():
    with pytest.raises(P.EncodeError, match="missing signal"):
        P.codec("nav").encode({"Tick": 1}, 0)
    with pytest.raises(P.EncodeError):
        P.cmd_values(1, [0.0] * 7)
    with pytest.raises(P.EncodeError):
        P.cmd_values(1, [0.0], [0.0] * 5)


def test_nan_is_sent_as_the_not_available_sentinel_and_rejected_as_non_finite():
    c = P.codec("nav")
    values = P.nav_values(1, 0.5, [0.0] * 10)
    values["Theta"] = math.nan
    frames = c.encode(values, 0)
    spec = c.by_id[0x105]
    raw = spec.decode_raw(dict(frames)[0x105])
    assert raw["Theta"] == -(1 << 23)
    rx = GroupReceiver(c)
    assert all(rx.feed(fid, d) is None for fid, d in frames)
    assert rx.stats.non_finite == 1 and rx.stats.groups == 0


def test_a_capture_decodes_with_plain_cantools():
    db = cantools.database.load_file(str(P.DBC_PATH))
    c = P.codec("cmd")
    frames = c.encode(P.cmd_values(77, [1000.0, -250.0, 3.0], [0.1]), 5)
    decoded = {db.get_message_by_frame_id(fid).name: db.decode_message(fid, d) for fid, d in frames}
    assert decoded["CMD_TICK"]["Tick"] == 77
    assert decoded["CMD_THRUST_A"]["Thrust0"] == 1000 and decoded["CMD_THRUST_A"]["Thrust1"] == -250
    assert decoded["CMD_FIN"]["Fin0"] == pytest.approx(0.1)
    assert {d["Counter"] for d in decoded.values()} == {5}


@pytest.mark.parametrize("group", GROUPS)
@settings(max_examples=200, deadline=None)
@given(data=st.data(), counter=st.integers(0, 15))
def test_fast_codec_paths_are_the_per_signal_rules_and_cantools(group, data, counter):
    """FrameSpec.encode / decode_checked use flat precompiled tables; they must agree bit for bit
    with the generic per-signal path (SignalSpec.to_raw / from_raw / in_range) and with cantools."""
    c = P.codec(group)
    values = data.draw(_values_strategy(group))
    for spec in c.frames:
        assert spec._fast
        fast = spec.encode(values, counter)
        assert fast == spec._encode_generic(values, counter)
        raw = {sg.name: sg.to_raw(values[sg.name]) for sg in spec.signals}
        plain = spec.message.encode(raw | {"Counter": counter, "CRC": fast[7]}, scaling=False)
        assert plain == fast  # cantools packs the same bits
        # decoding: any 8 bytes (not only what we encode), against the per-signal rules
        junk = data.draw(st.binary(min_size=8, max_size=8))
        for frame in (fast, junk):
            got_counter, got = spec.decode_checked(frame)
            expect_counter, expect = spec._decode_checked_generic(frame)
            assert got_counter == expect_counter == spec.decode_raw(frame)["Counter"]
            if isinstance(expect, str):
                assert got == expect
            else:
                assert got.keys() == expect.keys()
                assert all(got[k] == expect[k] or (math.isnan(got[k]) and math.isnan(expect[k])) for k in got)
