"""Mission model: validation results, waypoint conversion, file formats and their round trips."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from mission import formats
from mission import model as mm

LIM = mm.MissionLimits(depth_max_m=100.0, max_items=1000, origin=mm.Origin(43.0, 5.0, 0.0))
EXAMPLES = Path(mm.__file__).parent / "examples"


def result_of(item: mm.MissionItem, limits: mm.MissionLimits = LIM) -> int:
    try:
        mm.validate_item(item, limits, 0)
    except mm.ValidationError as e:
        return e.result
    return mm.ACCEPTED


@pytest.mark.parametrize("item, expected", [
    (mm.waypoint(10, 20, 5, 4), mm.ACCEPTED),
    (mm.waypoint(10, 20, 100.0, 4), mm.ACCEPTED),
    (mm.waypoint(10, 20, 100.5, 4), mm.INVALID_PARAM7),           # below the depth limit
    (mm.waypoint(10, 20, -1.0, 4), mm.INVALID_PARAM7),            # above the surface
    (mm.waypoint(10, 20, math.nan, 4), mm.INVALID_PARAM7),
    (mm.waypoint(10, 20, 5, -1), mm.INVALID_PARAM2),              # negative acceptance radius
    (mm.waypoint(30000, 0, 5), mm.INVALID_PARAM5_X),              # beyond the range limit
    (mm.MissionItem(16, 1, 5.0, 0.5, 0, 0, 1, 1, 5), mm.ACCEPTED),   # hold inside 0.5 m: held on the tightest circle
    (mm.MissionItem(16, 1, 5.0, 6, 0, 0, 1, 1, 5), mm.ACCEPTED),         # hold within 6 m
    (mm.MissionItem(16, 1, -1.0, 6, 0, 0, 1, 1, 5), mm.INVALID_PARAM1),  # negative hold time
    (mm.MissionItem(16, 1, 0.0, 4, 2.0, 0, 1, 1, 5), mm.ACCEPTED),       # pass radius
    (mm.MissionItem(16, 7, 0.0, 4, 0, 0, 1, 1, 5), mm.UNSUPPORTED_FRAME),  # LOCAL_ENU
    (mm.MissionItem(16, 10, 0.0, 4, 0, 0, 43.0, 5.0, -5), mm.UNSUPPORTED_FRAME),  # terrain alt
    (mm.MissionItem(22, 3, 0, 0, 0, 0, 43.0, 5.0, 10), mm.UNSUPPORTED),   # NAV_TAKEOFF
    (mm.MissionItem(177, 2, 1, 3), mm.ACCEPTED),                          # DO_JUMP (target checked per list)
    (mm.MissionItem(177, 2, 1.5, 3), mm.INVALID_PARAM1),
    (mm.MissionItem(177, 2, 1, -2), mm.INVALID_PARAM2),
    (mm.MissionItem(16, 6, 0, 4, 0, math.nan, 43.0001, 5.0001, -5), mm.ACCEPTED),
    (mm.MissionItem(16, 6, 0, 4, 0, math.nan, 43.0001, 5.0001, 5), mm.INVALID_PARAM7),  # altitude > 0
    (mm.MissionItem(16, 6, 0, 4, 0, math.nan, 95.0, 5.0, -5), mm.INVALID_PARAM5_X),
    (mm.MissionItem(16, 6, 0, 4, 0, math.nan, 43.0, 190.0, -5), mm.INVALID_PARAM6_Y),
    (mm.MissionItem(16, 0, 0, 4, 0, math.nan, 43.0001, 5.0001, -150), mm.INVALID_PARAM7),  # AMSL
    (mm.change_speed(1.5), mm.ACCEPTED),
    (mm.change_speed(2.6), mm.INVALID_PARAM2),
    (mm.change_speed(0.0), mm.INVALID_PARAM2),
    (mm.MissionItem(178, 2, 2.0, 1.0, -1, 0), mm.INVALID_PARAM1),   # climb speed
    (mm.return_to_launch(), mm.ACCEPTED),
    (mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 6, 0, 0, 0, 0, 43.0, 5.0, 0, mission_type=2), mm.ACCEPTED),
    (mm.MissionItem(16, 6, 0, 0, 0, 0, 43.0, 5.0, 0, mission_type=2), mm.UNSUPPORTED),
    (mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 6, 4, 0, 0, 0, 43.0, 5.0, 0, mission_type=1),
     mm.ACCEPTED),
    (mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 6, 2, 0, 0, 0, 43.0, 5.0, 0, mission_type=1),
     mm.INVALID_PARAM1),
])
def test_item_validation_results(item, expected):
    assert result_of(item) == expected


def test_too_many_items_is_no_space():
    m = mm.Mission(tuple(mm.waypoint(1, 1, 1) for _ in range(1001)))
    with pytest.raises(mm.ValidationError) as e:
        mm.validate_mission(m, LIM)
    assert e.value.result == mm.NO_SPACE


def test_waypoints_local_global_speed_return():
    o = LIM.origin
    lat, lon = o.to_latlon(100.0, -50.0)
    m = mm.Mission((
        mm.waypoint(10, 20, 5, 0),                        # default radius
        mm.change_speed(2.0),
        mm.MissionItem(16, 6, 0, 3.0, 0, math.nan, lat, lon, -12.0),
        mm.MissionItem(178, 2, 1, -2.0, -1, 0),           # back to cruise speed
        mm.MissionItem(16, 0, 0, 0, 0, 0, lat, lon, -7.0),  # AMSL: origin alt 0 -> depth 7
        mm.return_to_launch(),
    ))
    mm.validate_mission(m, LIM)
    wps = mm.to_waypoints(m, o, 1.5, 4.0)
    assert [w.seq for w in wps] == [0, 2, 4, 5]
    assert wps[0] == mm.Waypoint(10, 20, 5, 4.0, 1.5, 0)
    assert wps[1].north_m == pytest.approx(100.0, abs=1e-6) and wps[1].east_m == pytest.approx(-50.0, abs=1e-6)
    assert (wps[1].depth_m, wps[1].acceptance_radius_m, wps[1].speed_mps) == (12.0, 3.0, 2.0)
    assert (wps[2].depth_m, wps[2].speed_mps) == (7.0, 1.5)
    assert wps[3] == mm.Waypoint(0.0, 0.0, 0.0, 4.0, 1.5, 5)


def test_origin_conversion_inverse():
    o = mm.Origin(-33.9, 151.2)
    for n, e in [(0, 0), (1234.5, -987.6), (-5000, 5000)]:
        lat, lon = o.to_latlon(n, e)
        assert o.to_ne(lat, lon) == pytest.approx((n, e), abs=1e-6)


def test_example_box_is_valid_and_box_shaped():
    m = formats.load(EXAMPLES / "box.yaml")
    mm.validate_mission(m, LIM)
    wps = mm.to_waypoints(m, LIM.origin, 1.5, 4.0)
    nav = [w for w in wps if m.items[w.seq].command == mm.CMD_NAV_WAYPOINT]
    assert 4 <= len(nav) <= 6
    assert all(5.0 <= w.depth_m <= 20.0 and w.acceptance_radius_m == 4.0 and w.speed_mps == 1.5 for w in nav)
    legs = [math.dist((a.north_m, a.east_m), (b.north_m, b.east_m)) for a, b in zip(nav, nav[1:])]
    assert all(30.0 <= d <= 120.0 for d in legs), legs  # long next to the 12.5 m turn radius
    # box-shaped: every leg runs north-south or east-west
    assert all(abs(a.north_m - b.north_m) < 1e-9 or abs(a.east_m - b.east_m) < 1e-9 for a, b in zip(nav, nav[1:]))
    assert m.items[-1].command == mm.CMD_NAV_RETURN_TO_LAUNCH and wps[-1].depth_m == 0.0


# ------------------------------------------------------------------------ round trips (hypothesis)
finite = st.floats(-1e6, 1e6, allow_nan=False)
small = st.floats(0, 100, allow_nan=False)
param4 = st.one_of(st.just(math.nan), st.floats(-180, 180, allow_nan=False))


@st.composite
def items(draw):
    kind = draw(st.sampled_from(["local", "global", "amsl", "speed", "rtl", "raw"]))
    ac = draw(st.booleans())
    if kind == "local":
        it = mm.MissionItem(16, 1, draw(st.sampled_from([0.0, 2.5])), draw(small), 0.0, draw(param4),
                            draw(finite), draw(finite), draw(small))
    elif kind in ("global", "amsl"):
        frame = draw(st.sampled_from([0, 5]) if kind == "amsl" else st.sampled_from([3, 6]))
        it = mm.MissionItem(16, frame, 0.0, draw(small), 0.0, draw(param4), draw(st.floats(-90, 90)),
                            draw(st.floats(-180, 180)), draw(st.floats(-200, 10)))
    elif kind == "speed":
        it = mm.change_speed(draw(st.floats(0.1, 3)))
    elif kind == "rtl":
        it = mm.return_to_launch()
    else:
        p = [draw(st.one_of(st.just(math.nan), finite)) for _ in range(4)]
        it = mm.MissionItem(draw(st.integers(0, 65535)), draw(st.integers(0, 21)), *p, draw(finite), draw(finite),
                            draw(finite))
    if not ac:
        from dataclasses import replace
        it = replace(it, autocontinue=False)
    return it


missions = st.lists(items(), max_size=25).map(lambda xs: mm.Mission(tuple(xs)))


@settings(max_examples=150, deadline=None)
@given(missions)
def test_formats_round_trip(m):
    for fmt in formats.FORMATS:
        back = formats.parse(formats.format_as(m, fmt), fmt)
        assert back.same(m), fmt


@settings(max_examples=60, deadline=None)
@given(missions, st.permutations(list(formats.FORMATS)))
def test_format_chain_round_trip(m, order):
    cur = m
    for fmt in list(order) + [order[0]]:
        cur = formats.parse(formats.format_as(cur, fmt), fmt)
    assert cur.same(m)


@settings(max_examples=100, deadline=None)
@given(missions)
def test_wire_normalization_is_idempotent_and_json_round_trips(m):
    n = m.normalized()
    assert n.normalized().same(n)
    assert mm.Mission.from_json(json.loads(json.dumps(n.to_json()))).same(n)


def test_plan_file_shape():
    m = formats.load(EXAMPLES / "box.yaml")
    doc = json.loads(formats.format_plan(m, mm.Origin(43, 5, 0)))
    assert doc["fileType"] == "Plan" and doc["mission"]["plannedHomePosition"] == [43, 5, 0]
    assert [i["command"] for i in doc["mission"]["items"]] == [i.command for i in m.items]
    assert doc["mission"]["items"][1]["params"][3] is None  # NaN yaw -> null


@pytest.mark.parametrize("text, fmt, fragment", [
    ("QGC WPL 110\n0\t1\t1\t16\t0\t0\t0\t0\t1\t1\n", "wpl", "12 fields"),
    ("QGC WPL 110\n1\t1\t1\t16\t0\t0\t0\t0\t1\t1\t1\t1\n", "wpl", "sequence"),
    ("hello", "wpl", "header"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem"}]}}', "plan", "SimpleItem"),
    ("items:\n  - waypoint: {north: 1, depth: 2}\n", "yaml", "east"),
    ("items:\n  - speed: fast\n", "yaml", "number"),
    ("items:\n  - takeoff: 3\n", "yaml", "exactly one"),
])
def test_parse_errors_name_the_problem(text, fmt, fragment):
    with pytest.raises(formats.FormatError, match=fragment):
        formats.parse(text, fmt)
