"""Fly-by waypoints (autopilot/core/flyby.py, the guidance's turns, the executor's reached rule), and the
planned path a run is measured against (mission/deviation.py).

The guidance tests fly the reference alone (the virtual vehicle the controller tracks to centimetres
in SIL) through the real mission executor, as the pilot's tick does; the SIL box test is in test_sil.py.
"""

from __future__ import annotations

import math

import pytest

from autopilot.core import flyby
from autopilot.core.guidance import GuidanceSettings, Waypoint, WaypointGuidance
from autopilot.sim.scenarios import SCENARIOS
from mission import executor as mex
from mission import formats
from mission import model as mm
from mission.deviation import distance_to_path_m, plan_deviation, planned_path

BOX = "mission/examples/box.yaml"
NOMINAL = SCENARIOS["box_mission"].nominal
DT = 0.01


def line_distance(p, a, b) -> float:
    """Horizontal distance of ``p`` from the infinite line through ``a`` and ``b``."""
    dn, de = b[0] - a[0], b[1] - a[1]
    return abs(-(p[0] - a[0]) * de + (p[1] - a[1]) * dn) / math.hypot(dn, de)


def test_a_right_angle_corner_starts_and_ends_a_radius_from_the_waypoint():
    c = flyby.plan_corner((0, 0, 0), (50, 0, 0), (50, 60, 0), 12.5, 4.0)
    assert c.clockwise  # north then east: a right turn seen from above
    assert c.anticipation_m == pytest.approx(12.5)
    assert c.cut_m == pytest.approx(12.5 * (math.sqrt(2) - 1))  # 5.18 m: the 5.2 m
    # the arc's circle touches both legs: its centre is one radius from each line, inside the corner
    assert c.centre_ne == pytest.approx((37.5, 12.5))
    assert line_distance(c.centre_ne, (0, 0), (50, 0)) == pytest.approx(12.5)
    assert line_distance(c.centre_ne, (50, 0), (50, 60)) == pytest.approx(12.5)
    assert math.dist(c.centre_ne, (50, 0)) - c.radius_m == pytest.approx(c.cut_m)


def test_short_legs_tighten_the_turn_and_too_short_ones_fly_over():
    c = flyby.plan_corner((0, 0, 0), (10, 0, 0), (10, 10, 0), 12.5, 4.0)
    assert c.anticipation_m == pytest.approx(5.0)  # half of each leg
    assert c.radius_m == pytest.approx(5.0)
    assert flyby.plan_corner((0, 0, 0), (6, 0, 0), (6, 6, 0), 12.5, 4.0) is None  # 3 m: under the 4 m circle
    assert flyby.plan_corner((0, 0, 0), (50, 0, 0), (100, 0, 0), 12.5, 4.0) is None  # straight on
    assert flyby.plan_corner((0, 0, 0), (50, 0, 0), (50, 60, 0), 0.0, 4.0) is None  # turn_radius_m 0: fly-over
    # sharper than a right angle: the circle shrinks so the cut stays a right angle's (5.2 m) ...
    sharp = flyby.plan_corner((0, 0, 0), (50, 0, 0), (50 - 25, 25 * math.sqrt(3), 0), 12.5, 4.0)  # 120 degrees
    assert sharp.cut_m == pytest.approx(12.5 * (math.sqrt(2) - 1)) and sharp.radius_m < 12.5
    # ... and a near reversal, whose circle would be tighter than the vehicle turns, is flown over
    assert flyby.plan_corner((0, 0, 0), (50, 0, 0), (0, 5, 0), 12.5, 4.0) is None


def test_a_gentle_corner_is_flown_at_the_legs_own_circle():
    # 30 degrees: the 20.6 m circle of 1.5 m/s cuts 0.74 m, inside a right angle's 5.2 m at 12.5 m
    b, c = (50, 0, 0), (50 + 50 * math.cos(math.radians(30)), 50 * math.sin(math.radians(30)), 0)
    corner = flyby.plan_corner((0, 0, 0), b, c, 12.5, 4.0, fast_radius_m=20.6)
    assert corner.radius_m == 20.6
    sharp = flyby.plan_corner((0, 0, 0), (50, 0, 0), (50, 60, 0), 12.5, 4.0, fast_radius_m=20.6)
    assert sharp.radius_m == 12.5  # 90 degrees at 20.6 m would cut 8.5 m


def fly_mission(path: str, seconds: float = 400.0, settings: GuidanceSettings | None = None):
    """The pilot's mission loop (executor -> guidance) with the vehicle on its reference."""
    mission = formats.load(path)
    plan = mex.compile_plan(mission, mm.MissionLimits(), 1.5)
    g = WaypointGuidance(NOMINAL, (0.0,) * 10, (), settings or GuidanceSettings(), DT)
    g.hold()
    ex = mex.MissionExecutor(plan, g.min_loiter_radius_m, None, 15.0, g.settings.turn_radius_m)
    track, reached, events, t = [], [], [], 0.0
    while t < seconds:
        pos = tuple(g.vehicle.sd[:3])
        up = ex.update(t, pos)
        cmd = up.command
        if isinstance(cmd, mex.Leg):
            g.set_waypoints([Waypoint(n, e, d, acc, cmd.speed_mps if i == 0 else None)
                             for i, (n, e, d, acc) in enumerate(cmd.points)], start=cmd.start)
        elif cmd is not None:
            raise AssertionError(f"the box has no {cmd}")
        reached += up.reached
        events += up.events
        track.append(pos)
        if up.finished:
            break
        g.step(DT)
        t += DT
    return mission, track, reached, events


@pytest.fixture(scope="module")
def box_flight():
    return fly_mission(BOX)


def test_the_box_is_flown_within_the_corner_cut_of_its_plan(box_flight):
    mission, track, reached, events = box_flight
    assert reached == [1, 2, 3, 4, 5], events  # 5 of 5 navigation items, none missed
    dev = plan_deviation(planned_path(mission, (0, 0, 0)), track)
    # fly-over turned after each waypoint and swung 20-22 m outside the box
    assert dev["plan_deviation_max_m"] <= 6.0, dev
    # nowhere outside the box: a fly-by cuts corners inside, it does not overshoot them
    assert max(p[0] for p in track) <= 50.0 + 1.0 and min(p[0] for p in track) >= -60.0 - 1.0
    assert max(p[1] for p in track) <= 60.0 + 1.0 and min(p[1] for p in track) >= -1.0


def test_the_turn_starts_before_the_waypoint(box_flight):
    _, track, _, _ = box_flight
    # on the first leg (due north to 50 N 0 E) the reference leaves the leg's line before it is
    # level with the waypoint: by 45 N it is turning east
    first_leg = [p for p in track if p[0] < 45.0 and p[1] < 10.0]
    assert max(p[1] for p in first_leg) > 0.3


def test_fly_over_is_kept_where_asked():
    # turn_radius_m 0: every waypoint flown over, the vehicle swings outside the box again
    _, track, reached, _ = fly_mission(BOX, settings=GuidanceSettings(turn_radius_m=0.0))
    assert reached == [1, 2, 3, 4, 5]
    assert max(p[1] for p in track) > 70.0


def test_a_fly_by_waypoint_is_reached_within_acceptance_plus_cut():
    """A vehicle that passes 5 m inside the corner (acceptance 4 m) reaches it (fly-over: missed)."""
    m = mm.mission_of([mm.waypoint(50, 0, 0, 4.0), mm.waypoint(50, 60, 0, 4.0), mm.waypoint(0, 60, 0, 4.0)])
    plan = mex.compile_plan(m, mm.MissionLimits(), 1.5)
    e = mex.MissionExecutor(plan, lambda v: 13.74 * v, None, 15.0, turn_radius_m=12.5)
    e.update(0.0, (0.0, 0.0, 0.0))
    e.previous = (0.0, 0.0, 0.0)
    # along a path through the arc's middle: 5.0 m from the corner at closest
    k = 5.0 / math.sqrt(2)
    up = e.update(1.0, (50 - k, k, 0.0))
    assert up.reached == [0]


def test_a_hold_or_pass_radius_waypoint_is_flown_over_and_the_one_before_an_rtl_turns_home():
    items = [mm.waypoint(50, 0, 0, 4.0), mm.waypoint(50, 60, 0, 4.0), mm.return_to_launch()]
    held = mm.MissionItem(mm.CMD_NAV_WAYPOINT, mm.MAV_FRAME_LOCAL_NED, 5.0, 4.0, 0.0, math.nan, 50, 0, 0)
    for first, points in ((items[0], 2), (held, 1)):
        plan = mex.compile_plan(mm.mission_of([first, *items[1:]]), mm.MissionLimits(), 1.5)
        e = mex.MissionExecutor(plan, lambda v: 13.74 * v, None, 15.0, turn_radius_m=12.5)
        assert len(e.update(0.0, (0, 0, 0)).command.points) == points
    plan = mex.compile_plan(mm.mission_of(items), mm.MissionLimits(), 1.5)
    e = mex.MissionExecutor(plan, lambda v: 13.74 * v, None, 15.0, turn_radius_m=12.5)
    e.update(0.0, (0, 0, 0))
    assert e.update(1.0, (50, 0, 0)).reached == [0]
    leg = e.update(1.01, (50, 0, 0)).command  # the next tick: the leg to the second, toward home
    assert leg.points[1][:3] == (0.0, 0.0, 0.0)


def test_distance_to_the_planned_path():
    path = [(0, 0, 0), (10, 0, 0), (10, 10, 0)]
    assert distance_to_path_m((5, 3, 0), path) == pytest.approx(3.0)
    assert distance_to_path_m((12, 5, 4), path) == pytest.approx(math.hypot(2, 4))
    assert distance_to_path_m((-3, -4, 0), path) == pytest.approx(5.0)  # before the start: to the start
    dev = plan_deviation(path, [(5, 3, 0), (5, 0, 0)])
    assert dev == {"plan_deviation_max_m": pytest.approx(3.0), "plan_deviation_rms_m": pytest.approx(math.sqrt(4.5))}
