"""The fence at upload, against a real vehicle process over UDP loopback (pymavlink client): a
mission whose leg leaves the stored fence is refused with the item named, and the previous mission
stays; a fence the stored mission leaves is accepted with a warning."""

from __future__ import annotations

import pytest

from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import Gcs, ServerProcess, read_state_mission

#: A U-shaped inclusion area (north up): two arms 0-100 m north, joined at the south, notch at east 40-60.
U_AREA = [(0, 0), (100, 0), (100, 40), (20, 40), (20, 60), (100, 60), (100, 100), (0, 100)]


def fence_list(vertices=U_AREA) -> mm.Mission:
    n = len(vertices)
    return mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.MAV_FRAME_LOCAL_NED,
                                         n, 0, 0, 0, north, east, 0) for north, east in vertices],
                         mm.MISSION_TYPE_FENCE)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with ServerProcess(tmp_path_factory.mktemp("fence_state")) as s:
        yield s


@pytest.fixture
def client(server):
    with MissionClient(server.url, timeout_s=0.5, retries=4) as c:
        c.clear(mm.MISSION_TYPE_ALL)
        yield c


def test_a_leg_across_the_notch_is_refused_the_item_named_and_the_previous_mission_kept(server, client):
    client.upload(fence_list())
    inside = mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 10, 5), mm.waypoint(10, 10, 5)))
    client.upload(inside)
    # both ends inside the U (one in each arm), the leg between them crosses the notch
    across = mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 20, 5), mm.waypoint(90, 80, 5)))
    with pytest.raises(MissionError) as e:
        client.upload(across)
    assert e.value.result == mm.INVALID
    assert "item 2 leg leaves fence" in str(e.value)
    assert client.download().same(inside.normalized())
    assert read_state_mission(server.state_dir).same(inside.normalized())


def test_a_waypoint_outside_is_refused_as_its_x(server, client):
    client.upload(fence_list())
    with pytest.raises(MissionError) as e:
        client.upload(mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(150, 10, 5))))
    assert e.value.result == mm.INVALID_PARAM5_X and "item 1 outside fence" in str(e.value)


def test_without_a_fence_the_same_mission_is_accepted(client):
    across = mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 20, 5), mm.waypoint(90, 80, 5)))
    client.upload(across)
    assert client.download().same(across.normalized())


def test_a_fence_the_stored_mission_leaves_is_accepted_with_a_warning(server, client):
    client.upload(mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 50, 5))))
    g = Gcs(server.url, sysid=252)  # by hand: the explaining STATUSTEXT goes to the uploader only
    try:
        g.connect()
        items = fence_list().items
        g.mav.mission_count_send(1, 1, len(items), mm.MISSION_TYPE_FENCE)
        texts = []
        while (m := g.recv(["MISSION_REQUEST_INT", "MISSION_ACK", "STATUSTEXT"], 2.0)) is not None:
            if m.get_type() == "MISSION_ACK":
                break
            if m.get_type() == "STATUSTEXT":
                texts.append(m.text)
                continue
            it = items[m.seq]
            g.mav.mission_item_int_send(1, 1, m.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
                                        it.param4, it.x_int(), it.y_int(), it.z, mm.MISSION_TYPE_FENCE)
        assert m is not None and m.type == mm.ACCEPTED
        texts += [m.text for m in g.collect(["STATUSTEXT"], 0.3)]
    finally:
        g.close()
    assert "fence: mission item 1 is outside it" in texts
    assert client.download(mm.MISSION_TYPE_FENCE).same(fence_list().normalized())


def test_a_broken_polygon_is_refused(client):
    items = list(fence_list().items)
    items[3] = mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.MAV_FRAME_LOCAL_NED, 5, 0, 0, 0,
                              20, 40, 0, mission_type=mm.MISSION_TYPE_FENCE)
    with pytest.raises(MissionError) as e:
        client.upload(mm.Mission(tuple(items), mm.MISSION_TYPE_FENCE))
    assert e.value.result == mm.INVALID and "fence item 3" in str(e.value)
    assert len(client.download(mm.MISSION_TYPE_FENCE)) == 0
