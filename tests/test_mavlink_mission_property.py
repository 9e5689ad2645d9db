"""Property: whatever mission a ground station uploads, the vehicle answers as the MAVLink mission
protocol and the vehicle's documented limits say, and the active mission is then exactly the new one
(accepted) or exactly the previous one (refused).

The oracle is independent of the code under test: each generated item is a MISSION_ITEM_INT as the
MAVLink spec lays out its fields (x/y as degrees x 1e7 in the global frames, metres x 1e4 in
MAV_FRAME_LOCAL_NED; params and z as float32), made by plain arithmetic here and labelled, by how it
was made, with the MAV_MISSION_RESULT it must get (at most one fault an item). The upload and the
download are raw pymavlink messages, not ``mission.client``; the expected answer is the first faulty
item's result (NO_SPACE first for a list that is too long); the list that comes back down must be the
very fields sent, and the vehicle's plan must put each local waypoint where the spec's scale says.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
from autopilot.links.mavlink.vehicle import StandaloneVehicle
from mission import model as mm
from tests.mavlink_fixtures import Gcs, mavlink

MAX_ITEMS = 30
ORIGIN = mm.Origin(10.0, 20.0)
LOCAL_NED, MISSION_FRAME, GLOBAL_RELATIVE_ALT_INT = 1, 2, 6   # MAV_FRAME
WAYPOINT, RTL, CHANGE_SPEED = 16, 20, 178                        # MAV_CMD
UNSUPPORTED_COMMANDS = (21, 22, 183, 201)  # NAV_LAND, NAV_TAKEOFF, DO_SET_SERVO, DO_SET_ROI: not for an AUV
UNSUPPORTED_NAV_FRAMES = (4, 7, 8)         # LOCAL_ENU, LOCAL_OFFSET_NED, BODY_NED
METRES_PER_DEG = 111_195.0                 # a degree of latitude, for a check to 2 %


class Wire(NamedTuple):
    """The fields of one MISSION_ITEM_INT, and the MAV_MISSION_RESULT the item alone must get."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    result: int = mavlink.MAV_MISSION_ACCEPTED


def f32(v: float) -> float:
    """``v`` as the float32 the wire carries."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def wire_items(lim: mm.MissionLimits):
    """Items, each with its known answer, for a vehicle with limits ``lim`` (depth, acceptance, speed)."""
    metres = st.floats(-500, 500)
    depth_ok = st.floats(0, lim.depth_max_m - 0.01)
    acc_ok = st.floats(0, lim.acceptance_max_m)

    def local(n, e, z, acc, result=mavlink.MAV_MISSION_ACCEPTED, frame=LOCAL_NED):
        return Wire(WAYPOINT, frame, (0.0, f32(acc), 0.0, 0.0), round(n * 1e4), round(e * 1e4), f32(z), result)

    def global_(dlat, dlon, depth, acc):
        return Wire(WAYPOINT, GLOBAL_RELATIVE_ALT_INT, (0.0, f32(acc), 0.0, 0.0), round((ORIGIN.lat_deg + dlat) * 1e7),
                    round((ORIGIN.lon_deg + dlon) * 1e7), f32(-depth))  # relative altitude: up is positive

    def speed(kind, v, result=mavlink.MAV_MISSION_ACCEPTED):
        return Wire(CHANGE_SPEED, MISSION_FRAME, (float(kind), f32(v), 0.0, 0.0), 0, 0, 0.0, result)

    return st.one_of(
        st.builds(local, metres, metres, depth_ok, acc_ok),
        st.builds(global_, st.floats(-0.002, 0.002), st.floats(-0.002, 0.002), depth_ok, acc_ok),
        st.builds(local, metres, metres, st.floats(lim.depth_max_m + 0.1, lim.depth_max_m + 50), acc_ok,
                  st.just(mavlink.MAV_MISSION_INVALID_PARAM7)),                       # below the depth limit
        st.builds(local, metres, metres, st.floats(-50, -0.01), acc_ok,
                  st.just(mavlink.MAV_MISSION_INVALID_PARAM7)),                       # above the surface
        st.builds(local, metres, metres, depth_ok, st.floats(lim.acceptance_max_m + 0.1, lim.acceptance_max_m + 100),
                  st.just(mavlink.MAV_MISSION_INVALID_PARAM2)),                       # acceptance radius too large
        st.builds(local, metres, metres, depth_ok, acc_ok, st.just(mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
                  st.sampled_from(UNSUPPORTED_NAV_FRAMES)),
        st.builds(speed, st.sampled_from([0, 1]), st.one_of(st.floats(0.1, lim.speed_max_mps), st.sampled_from([-1, -2]))),
        st.builds(speed, st.sampled_from([0, 1]), st.floats(lim.speed_max_mps + 0.1, lim.speed_max_mps + 5),
                  st.just(mavlink.MAV_MISSION_INVALID_PARAM2)),
        st.just(Wire(RTL, MISSION_FRAME, (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0)),
        st.builds(lambda c: Wire(c, MISSION_FRAME, (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0, mavlink.MAV_MISSION_UNSUPPORTED),
                  st.sampled_from(UNSUPPORTED_COMMANDS)),
    )


def expected_result(items: list[Wire]) -> int:
    if len(items) > MAX_ITEMS:
        return mavlink.MAV_MISSION_NO_SPACE
    return next((w.result for w in items if w.result != mavlink.MAV_MISSION_ACCEPTED), mavlink.MAV_MISSION_ACCEPTED)


def upload(g: Gcs, items: list[Wire]) -> int | None:
    """MISSION_COUNT, then each MISSION_ITEM_INT the vehicle requests; the MISSION_ACK's type."""
    g.mav.mission_count_send(1, 1, len(items), 0)
    while True:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 2.0)
        if m is None or m.get_type() == "MISSION_ACK":
            return None if m is None else m.type
        w = items[m.seq]
        g.mav.mission_item_int_send(1, 1, m.seq, w.frame, w.command, 0, 1, *w.params, w.x, w.y, w.z, 0)


def download(g: Gcs) -> list[tuple]:
    """The vehicle's mission as the MISSION_ITEM_INT fields it sends."""
    g.mav.mission_request_list_send(1, 1, 0)
    count = g.recv("MISSION_COUNT", 2.0)
    assert count is not None, "no MISSION_COUNT"
    out = []
    for seq in range(count.count):
        g.mav.mission_request_int_send(1, 1, seq, 0)
        m = g.recv("MISSION_ITEM_INT", 2.0, lambda m, s=seq: m.seq == s)
        assert m is not None, f"no MISSION_ITEM_INT {seq}"
        out.append((m.command, m.frame, (m.param1, m.param2, m.param3, m.param4), m.x, m.y, m.z))
    g.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, 0)
    return out


def fields(items: list[Wire]) -> list[tuple]:
    return [tuple(w[:6]) for w in items]


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    d = tmp_path_factory.mktemp("prop_state")
    srv = MavlinkServer(StandaloneVehicle(), ServerConfig(connect="udpin:127.0.0.1:0", state_dir=d,
                                                          max_items=MAX_ITEMS, origin=ORIGIN)).start()
    g = Gcs(f"udpout:127.0.0.1:{srv.local_port}")
    g.connect()
    yield srv, g, {"accepted": []}
    g.close()
    srv.stop()


def assert_flown_where_the_spec_says(srv, items: list[Wire]) -> None:
    """The plan's waypoints at the spec's scale: local x/y in 1e-4 m, global x/y in 1e-7 degrees."""
    steps = {s.seq: s for s in srv.active_mission().plan.steps}
    for seq, w in enumerate(items):
        if w.command != WAYPOINT:
            continue
        n, e, depth = steps[seq].point
        if w.frame == LOCAL_NED:
            assert (n, e, depth) == pytest.approx((w.x * 1e-4, w.y * 1e-4, max(0.0, w.z)), abs=1e-6)
        else:
            want_n = (w.x * 1e-7 - ORIGIN.lat_deg) * METRES_PER_DEG
            assert n == pytest.approx(want_n, rel=0.02, abs=0.5) and depth == pytest.approx(max(0.0, -w.z), abs=1e-6)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_vehicle_answers_as_the_protocol_and_its_limits_say(link, data):
    srv, g, state = link
    g.heartbeat()  # a ground station stays one
    items = data.draw(st.lists(wire_items(srv.limits()), min_size=1, max_size=MAX_ITEMS + 3))
    want = expected_result(items)
    assert upload(g, items) == want
    if want == mavlink.MAV_MISSION_ACCEPTED:
        state["accepted"] = items
        assert_flown_where_the_spec_says(srv, items)
    assert download(g) == fields(state["accepted"])  # the new list, or the previous one intact
