"""Every rejection case of the receiver, the kept last valid sample and its age (in-process)."""

from __future__ import annotations

import math
import uuid

import can
import pytest
from hypothesis import given, settings, strategies as st

from autopilot.links.can import faults as F
from autopilot.links.can import protocol as P
from autopilot.links.can.link import CanVehicleLink
from autopilot.links.can.peer import reference_state
from autopilot.links.can.validation import REJECT_REASONS, GroupReceiver
from autopilot.links.can.vehicle import CanNavPublisher


def nav_frames(tick: int, counter: int) -> list[can.Message]:
    return [can.Message(arbitration_id=fid, data=d, is_extended_id=False)
            for fid, d in P.codec("nav").encode(P.nav_values(tick, tick * 0.01, reference_state(tick)), counter)]


def feed_all(rx: GroupReceiver, frames) -> list:
    return [v for m in frames if (v := rx.feed(m.arbitration_id, m.data, is_extended=m.is_extended_id,
                                               is_remote=m.is_remote_frame)) is not None]


def only(rx: GroupReceiver, **expected) -> None:
    d = rx.stats.as_dict()
    for r in REJECT_REASONS:
        assert d[r] == expected.get(r, 0), (r, d)


@pytest.fixture
def rx():
    r = GroupReceiver(P.codec("nav"))
    assert len(feed_all(r, nav_frames(0, 0))) == 1
    return r


CASES = {
    "bad_checksum": (lambda f: F.corrupt_checksum(f, 2, 1), {"bad_checksum": 1, "incomplete_group": 1}),
    "bad_length": (lambda f: F.wrong_length(f, 3), {"bad_length": 1, "incomplete_group": 1}),
    "non_finite": (lambda f: F.non_finite(f, "Psi"), {"non_finite": 1, "incomplete_group": 1}),
    "out_of_range": (lambda f: F.out_of_range(f, "Q"), {"out_of_range": 1, "incomplete_group": 1}),
    "out_of_range_theta": (lambda f: F.set_value(f, "Theta", 1_600_000), {"out_of_range": 1, "incomplete_group": 1}),
    "incomplete": (lambda f: F.drop_frame(f, 4), {"incomplete_group": 1}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_faulty_group_is_rejected_counted_and_the_next_good_group_accepted(rx, case):
    make, expected = CASES[case]
    assert feed_all(rx, make(nav_frames(1, 1))) == []
    # the sender goes on with the next counter: only the faulty group is lost
    got = feed_all(rx, nav_frames(2, 2))
    assert len(got) == 1 and got[0]["Tick"] == 2
    only(rx, **expected)


def test_resending_a_group_under_the_same_counter_is_refused(rx):
    assert feed_all(rx, F.drop_frame(nav_frames(1, 1), -1)) == []  # NAV_PSI_R lost
    # a sender re-using counter 1 (a protocol violation) repeats NAV_TICK under that counter
    assert feed_all(rx, nav_frames(2, 1)) == []
    only(rx, incomplete_group=1, repeated_counter=7)
    assert rx.stats.groups == 1
    assert [g["Tick"] for g in feed_all(rx, nav_frames(3, 2))] == [3]


def test_unknown_id_inside_the_range_is_counted_and_ids_outside_are_ignored(rx):
    rx.feed(0x10F, F.unknown_id_frame(0x10F).data)
    rx.feed(0x300, bytes(8))
    rx.feed(0x100, bytes(8), is_extended=True)
    only(rx, unknown_id=1)
    assert rx.stats.ignored == 2


def test_remote_frame_counts_as_bad_length(rx):
    rx.feed(0x100, b"", is_remote=True)
    only(rx, bad_length=1)


def test_repeated_group_is_rejected_frame_by_frame(rx):
    assert feed_all(rx, nav_frames(1, 0)) == []  # same counter as the group accepted last
    only(rx, repeated_counter=7)


def test_skipped_counter_rejects_one_group_then_resynchronises(rx):
    assert feed_all(rx, nav_frames(1, 2)) == []  # counter 1 lost
    only(rx, skipped_counter=1)
    got = feed_all(rx, nav_frames(2, 3))
    assert [g["Tick"] for g in got] == [2]


def test_counter_wraps_modulo_16(rx):
    ticks = []
    for k in range(1, 40):
        ticks += [g["Tick"] for g in feed_all(rx, nav_frames(k, k & 0xF))]
    assert ticks == list(range(1, 40))
    only(rx)


def test_crc_is_bound_to_the_identifier(rx):
    frames = nav_frames(1, 1)
    moved = can.Message(arbitration_id=0x103, data=frames[2].data, is_extended_id=False)  # X_U payload on Y_V id
    rx.feed(moved.arbitration_id, moved.data)
    only(rx, bad_checksum=1)


def test_frames_of_a_group_may_arrive_in_any_order(rx):
    frames = nav_frames(1, 1)
    got = feed_all(rx, list(reversed(frames)))
    assert len(got) == 1


@settings(max_examples=200, deadline=None)
@given(index=st.integers(0, 6), byte=st.integers(0, 6), bit=st.integers(0, 7))
def test_any_single_bit_error_is_detected(index, byte, bit):
    r = GroupReceiver(P.codec("nav"))
    feed_all(r, nav_frames(0, 0))
    frames = nav_frames(1, 1)
    d = bytearray(frames[index].data)
    d[byte] ^= 1 << bit
    frames[index] = can.Message(arbitration_id=frames[index].arbitration_id, data=bytes(d), is_extended_id=False)
    assert feed_all(r, frames) == []
    assert r.stats.bad_checksum == 1


# --- the link: non-blocking poll, kept sample, age from the caller's clock ------------------------

@pytest.fixture
def pair():
    channel = f"t-{uuid.uuid4().hex}"
    pub = CanNavPublisher(bus=can.Bus(interface="virtual", channel=channel))
    link = CanVehicleLink(bus=can.Bus(interface="virtual", channel=channel))
    yield pub, link
    link.close()
    pub.close()


def test_latest_valid_sample_is_kept_with_its_age_and_faults_do_not_replace_it(pair):
    pub, link = pair
    assert link.latest_nav() is None and link.nav_age_s(5.0) == math.inf
    assert link.poll(10.0) == 0
    pub.send_nav(7, 1.25, reference_state(7))
    assert link.poll(10.0) == 1
    nav = link.latest_nav()
    assert nav.tick == 7 and nav.time_of_validity_s == pytest.approx(1.25) and nav.received_at_s == 10.0
    assert nav.state == pytest.approx(reference_state(7), abs=1e-3)
    # a corrupted group for tick 8 does not replace it; the age grows with the caller's clock
    pub.send_frames(F.corrupt_checksum(pub.nav_frames(8, 1.26, reference_state(8)), 0))
    assert link.poll(10.5) == 0
    assert link.latest_nav().tick == 7 and link.nav_age_s(10.5) == pytest.approx(0.5)
    assert link.stats.bad_checksum == 1 and link.stats.incomplete_group == 0
    pub.send_nav(9, 1.27, reference_state(9))  # the counter follows on: only the bad group is lost
    assert link.poll(11.0) == 1 and link.latest_nav().tick == 9 and link.latest_nav().received_at_s == 11.0
    assert link.stats.incomplete_group == 1 and link.stats.skipped_counter == 0
    # a whole group lost on the way: the next one is refused (skipped counter), then resync
    pub.nav_counter = pub.nav_counter + 1
    pub.send_nav(11, 1.29, reference_state(11))
    assert link.poll(11.5) == 0 and link.stats.skipped_counter == 1 and link.latest_nav().tick == 9
    pub.send_nav(12, 1.30, reference_state(12))
    assert link.poll(12.0) == 1 and link.latest_nav().tick == 12


def test_poll_is_bounded_so_a_flood_cannot_stall_the_loop():
    channel = f"t-{uuid.uuid4().hex}"
    tx = can.Bus(interface="virtual", channel=channel)
    link = CanVehicleLink(bus=can.Bus(interface="virtual", channel=channel), max_frames_per_poll=50)
    try:
        for _ in range(120):
            tx.send(can.Message(arbitration_id=0x10E, data=bytes(8), is_extended_id=False))
        link.poll(0.0)
        assert link.stats.unknown_id == 50 and link.stats.overflow_polls == 1
        link.poll(0.0)
        link.poll(0.0)
        assert link.stats.unknown_id == 120
    finally:
        link.close()
        tx.shutdown()


def test_status_carries_the_rejection_counts(pair):
    pub, link = pair
    pub.send_frames(F.wrong_length(pub.nav_frames(1, 0.0, reference_state(1)), 0))
    link.poll(0.0)
    link.send_status(mode="FAILSAFE", armed=False, faults=P.FAULT_NAV_STALE, nav_age_s=math.inf, overruns=5000,
                     loop_count=3, exec_time_s=0.0012, exec_time_max_s=0.2)
    pub.poll()
    s = pub.latest_status()
    assert s.mode == "FAILSAFE" and not s.armed and s.faults == P.FAULT_NAV_STALE
    assert math.isnan(s.nav_age_s)  # no valid sample yet
    assert s.overruns == 4095 and s.loop_count == 3  # a count saturates (never wraps); the loop count rolls
    assert s.exec_time_s == pytest.approx(0.0012) and s.exec_time_max_s == pytest.approx(0.065534)
    assert s.rejections["length"] == 1


def test_commands_roundtrip_and_disabled_commands_are_zero(pair):
    pub, link = pair
    link.send_commands(5, [11000.0, -1999.6, 2000.0, 3999.0, -4000.0], [0.25], saturated=True)
    cmd = pub.receive_commands(5, timeout_s=1.0)
    assert cmd.tick == 5 and cmd.thrusts == (11000.0, -2000.0, 2000.0, 3999.0, -4000.0, 0.0)
    assert cmd.fins[0] == pytest.approx(0.25) and cmd.enable and cmd.saturated and not cmd.failsafe
    link.send_commands(6, [11000.0], enable=False, failsafe=True)
    cmd = pub.receive_commands(6, timeout_s=1.0)
    assert cmd.thrusts == (0.0,) * 6 and not cmd.enable and cmd.failsafe
    assert pub.receive_commands(99, timeout_s=0.05) is None


def test_poll_on_a_quiet_bus_returns_at_once(pair):
    import time
    _, link = pair
    t0 = time.perf_counter()
    for _ in range(100):
        assert link.poll(1.0) == 0
    assert (time.perf_counter() - t0) / 100 < 0.002
