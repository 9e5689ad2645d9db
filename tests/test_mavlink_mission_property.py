"""Property: whatever mission a client uploads, the vehicle answers what the model's validation says,
and the active mission is then exactly the new one (accepted) or exactly the previous one (refused)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
from autopilot.links.mavlink.vehicle import StandaloneVehicle
from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import read_state_mission

MAX_ITEMS = 30


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    d = tmp_path_factory.mktemp("prop_state")
    srv = MavlinkServer(StandaloneVehicle(), ServerConfig(connect="udpin:127.0.0.1:0", state_dir=d,
                                                          max_items=MAX_ITEMS, origin=mm.Origin(10.0, 20.0))).start()
    c = MissionClient(f"udpout:127.0.0.1:{srv.local_port}", timeout_s=0.5, retries=3)
    c.connect()
    yield srv, c, d
    c.close()
    srv.stop()


depth = st.floats(-5, 130, allow_nan=False)
item = st.one_of(
    st.builds(mm.waypoint, st.floats(-500, 500), st.floats(-500, 500), depth, st.floats(-1, 120)),
    st.builds(lambda lat, lon, z, r: mm.MissionItem(16, 6, 0, r, 0, math.nan, lat, lon, z),
              st.floats(9.99, 10.01), st.floats(19.99, 20.01), st.floats(-130, 5), st.floats(0, 10)),
    st.builds(mm.change_speed, st.floats(-3, 4, allow_nan=False)),
    st.just(mm.return_to_launch()),
    st.builds(lambda c, f: mm.MissionItem(c, f, 0, 0, 0, 0, 1, 1, 1),
              st.sampled_from([16, 22, 177, 183, 21]), st.sampled_from([1, 2, 4, 7, 10])),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(item, min_size=1, max_size=MAX_ITEMS + 3))
def test_vehicle_answers_like_the_model(link, items):
    srv, c, d = link
    before = read_state_mission(d)
    m = mm.Mission(tuple(items)).normalized()  # what travels on the wire
    try:
        mm.validate_mission(m, srv.limits())
        expected = mm.ACCEPTED
    except mm.ValidationError as e:
        expected = e.result
    try:
        c.upload(m)
        got = mm.ACCEPTED
    except MissionError as e:
        got = e.result
    assert got == expected
    after = read_state_mission(d)
    if expected == mm.ACCEPTED:
        assert after.same(m) and srv.active_mission().mission.same(m)
    else:
        assert after.same(before) and srv.active_mission().mission.same(before)
    assert c.download().same(after)
