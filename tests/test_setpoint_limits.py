"""Position setpoints beyond LIM_RANGE_MAX or outside the stored fence are refused with a reason
(issue 20, defect 7): before, 1e7-3.4e38 m and a target outside the fence were taken without a word.
A real in-process server on a UDP socket, a pymavlink ground station and MissionClient."""

from __future__ import annotations

import time

from autopilot.links.mavlink.peers import SIGNING_OFF_WARNING
from mission import model as mm
from mission.client import MissionClient
from tests.test_fence_action_param import link  # noqa: F401 - the fixture: a standalone server and a GCS

POSITION_MASK = 0b110111111000  # x, y, z only
FENCE = mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, mm.MAV_FRAME_LOCAL_NED, 50.0)],
                      mm.MISSION_TYPE_FENCE)


def refusal(srv, g, north_m, east_m=0.0):
    """Send one position setpoint; the STATUSTEXT that refuses it, or None when it was accepted."""
    time.sleep(1.05)  # refusals are explained at most once a second
    g.collect(["STATUSTEXT"], 0.05)
    before = srv.latest_setpoint()
    g.heartbeat()  # a ground station keeps announcing itself: setpoints are taken from ground stations only
    g.mav.set_position_target_local_ned_send(1, 1, 1, 1, POSITION_MASK, north_m, east_m, 5.0, 0, 0, 0, 0, 0, 0, 0, 0)
    m = g.recv("STATUSTEXT", 1.0, lambda m: m.text != SIGNING_OFF_WARNING)  # not the greeting
    if m is None:
        sp = srv.latest_setpoint()
        assert sp is not before and (sp.north_m, sp.east_m) == (north_m, east_m)
        return None
    assert srv.latest_setpoint() is before  # refused: the previous setpoint stays
    return m.text


def test_setpoints_beyond_the_range_or_outside_the_fence_are_refused_with_a_reason(link):
    srv, g = link
    assert refusal(srv, g, 1e7).endswith("LIM_RANGE_MAX 20000 m")
    assert "LIM_RANGE_MAX" in refusal(srv, g, 3.4e38)
    assert refusal(srv, g, 0.0, 19_000.0) is None  # inside the range, no fence yet
    with MissionClient(f"udpout:127.0.0.1:{srv.local_port}", timeout_s=0.5) as c:
        c.upload(FENCE)
    assert refusal(srv, g, 60.0) == "setpoint refused: fence incl circle 0"
    assert refusal(srv, g, 30.0, 20.0) is None
