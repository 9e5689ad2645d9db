"""mission/fence.py: zones from a fence list, a point / loiter / leg against them, the mission's items named."""

from __future__ import annotations

import math

import pytest

from mission import fence as geofence
from mission import model as mm

U_AREA = [(0, 0), (100, 0), (100, 40), (20, 40), (20, 60), (100, 60), (100, 100), (0, 100)]


def polygon(vertices, command=mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    return [mm.MissionItem(command, mm.MAV_FRAME_LOCAL_NED, len(vertices), 0, 0, 0, n, e, 0, True,
                           mm.MISSION_TYPE_FENCE) for n, e in vertices]


def circle(n, e, r, command=mm.CMD_NAV_FENCE_CIRCLE_INCLUSION):
    return [mm.MissionItem(command, mm.MAV_FRAME_LOCAL_NED, r, 0, 0, 0, n, e, 0, True, mm.MISSION_TYPE_FENCE)]


def fence(*parts, max_depth=None) -> geofence.Geofence:
    items = [it for part in parts for it in part]
    return geofence.from_mission(mm.Mission(tuple(items), mm.MISSION_TYPE_FENCE), mm.Origin(), max_depth)


def test_points_in_a_non_convex_polygon():
    f = fence(polygon(U_AREA))
    assert f.breach(10, 10) is None and f.breach(90, 90) is None
    assert f.breach(50, 50) == "outside the inclusion polygon (fence items 0-7)"   # the notch
    assert f.breach(-1, 50) is not None and f.breach(50, 101) is not None
    assert f.breach(0, 50) is None   # on the edge counts as inside


def test_a_leg_between_two_inside_points_that_crosses_the_notch_leaves():
    f = fence(polygon(U_AREA))
    assert f.leg_breach((90, 20, 0), (90, 80, 0)) == "leaves the inclusion polygon (fence items 0-7)"
    assert f.leg_breach((10, 20, 0), (10, 80, 0)) is None
    assert f.leg_breach((90, 20, 0), (10, 20, 0)) is None


def test_exclusion_zones_and_circles():
    f = fence(circle(0, 0, 200), polygon([(40, 40), (60, 40), (60, 60), (40, 60)],
                                         mm.CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION),
              circle(-100, 0, 10, mm.CMD_NAV_FENCE_CIRCLE_EXCLUSION))
    assert f.breach(50, 50) == "inside the exclusion polygon (fence items 1-4)"
    assert f.breach(0, 199) is None and f.breach(0, 201) == "outside the inclusion circle (fence item 0)"
    assert f.breach(-100, 5) == "inside the exclusion circle (fence item 5)"
    # legs: a chord across the exclusion circle, a leg across the exclusion square, an inclusion chord
    assert f.leg_breach((-100, -50, 0), (-100, 50, 0)) == "enters the exclusion circle (fence item 5)"
    assert f.leg_breach((30, 50, 0), (70, 50, 0)) == "enters the exclusion polygon (fence items 1-4)"
    assert f.leg_breach((0, -190, 0), (0, 190, 0)) is None
    assert f.leg_breach((-150, -100, 0), (-150, 100, 0)) is None


def test_a_loiter_circle_must_fit_and_depth_counts():
    f = fence(circle(0, 0, 100), max_depth=30.0)
    assert f.breach(90, 0, radius_m=15) is not None and f.breach(90, 0, radius_m=9) is None
    assert f.breach(0, 0, 31.0) == "depth 31.0 m below the fence's 30 m"
    assert f.leg_breach((0, 0, 0), (10, 0, 31)) is not None


def test_mission_problems_name_each_item_and_the_jump_leg():
    fl = mm.Mission(tuple(polygon(U_AREA)), mm.MISSION_TYPE_FENCE)
    m = mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 10, 5), mm.waypoint(50, 50, 5),
                    mm.waypoint(90, 90, 5), mm.MissionItem(geofence.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, 1, 2)))
    probs = geofence.mission_problems(m, fl, mm.Origin())
    assert [(p.seq, p.result) for p in probs] == [(1, mm.INVALID), (2, mm.INVALID_PARAM5_X)]
    # item 1 is named for the jump's leg 90,90 -> 90,10 across the notch
    assert "leg from item 3 leaves" in str(probs[0]) and probs[1].short == "item 2 outside fence: incl poly 0-7"
    assert geofence.mission_problems(m, mm.Mission((), mm.MISSION_TYPE_FENCE), mm.Origin()) == []


def test_loiters_rtl_and_global_items():
    o = mm.Origin(43.0, 5.0)
    lat, lon = o.to_latlon(50, 50)
    fl = mm.Mission(tuple(circle(50, 50, 60)), mm.MISSION_TYPE_FENCE)
    loiter = mm.MissionItem(geofence.CMD_NAV_LOITER_TURNS, mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 2, 0, 30, 0,
                            lat, lon, -5)
    assert geofence.mission_problems(mm.Mission((loiter,)), fl, o) == []
    wide = mm.MissionItem(geofence.CMD_NAV_LOITER_TURNS, mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 2, 0, -65, 0,
                          lat, lon, -5)
    assert [p.seq for p in geofence.mission_problems(mm.Mission((wide,)), fl, o)] == [0]
    # RTL goes to the origin, 70.7 m from the centre: outside
    rtl = mm.Mission((mm.waypoint(50, 50, 5), mm.return_to_launch()))
    probs = geofence.mission_problems(rtl, fl, o)
    assert [p.seq for p in probs] == [1]
    # ... unless rally points exist: the nearest to the vehicle then (item 0) is inside
    rally = mm.mission_of([mm.MissionItem(mm.CMD_NAV_RALLY_POINT, mm.MAV_FRAME_LOCAL_NED, 0, 0, 0, 0, n, e, 0)
                           for n, e in [(60, 60), (-200, 0)]], mm.MISSION_TYPE_RALLY)
    assert geofence.mission_problems(rtl, fl, o, rally=rally) == []


def test_a_waypoint_passed_beside_or_held_counts_its_circle():
    fl = mm.Mission(tuple(circle(0, 0, 100)), mm.MISSION_TYPE_FENCE)
    o = mm.Origin()
    beside = mm.MissionItem(mm.CMD_NAV_WAYPOINT, mm.MAV_FRAME_LOCAL_NED, 0, 0, 15, math.nan, 90, 0, 5)
    held = mm.MissionItem(mm.CMD_NAV_WAYPOINT, mm.MAV_FRAME_LOCAL_NED, 20, 15, 0, math.nan, 90, 0, 5)
    plain = mm.waypoint(90, 0, 5)
    assert [p.seq for p in geofence.mission_problems(mm.Mission((beside, held, plain)), fl, o)] == [0, 1]


def test_a_broken_polygon_is_named():
    items = polygon(U_AREA)
    items[5] = polygon([(0, 0), (1, 0), (1, 1)])[0]
    with pytest.raises(mm.ValidationError) as e:
        geofence.from_mission(mm.Mission(tuple(items), mm.MISSION_TYPE_FENCE), mm.Origin())
    assert e.value.seq == 5 and e.value.result == mm.INVALID
    with pytest.raises(mm.ValidationError):
        geofence.from_mission(mm.Mission(tuple(polygon(U_AREA)[:6]), mm.MISSION_TYPE_FENCE), mm.Origin())


def test_upload_check_refuses_the_mission_not_the_fence():
    fl = mm.Mission(tuple(polygon(U_AREA)), mm.MISSION_TYPE_FENCE)
    bad = mm.Mission((mm.waypoint(90, 20, 5), mm.waypoint(90, 80, 5)))
    limits = mm.MissionLimits()
    refused, warning = geofence.upload_check(bad, {1: fl}, limits)
    assert refused.seq == 1 and warning is None
    refused, warning = geofence.upload_check(fl, {0: bad}, limits)
    assert refused is None and warning == "fence: mission item 1 is outside it"
    assert geofence.upload_check(bad, {1: mm.Mission((), 1)}, limits) == (None, None)
    assert math.isfinite(limits.depth_max_m)
