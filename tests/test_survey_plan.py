"""mission/survey.py: the lawnmower's lines cover the polygon, lines too close for a turn are
interleaved and joined by arcs the vehicle can fly, each line has its lead-in, repeats are a
DO_JUMP, and validate's turn warning catches a pattern without lead-ins."""

from __future__ import annotations

import math

import pytest

from mission import model as mm
from mission import survey

RECT = [(0, 0), (200, 0), (200, 150), (0, 150)]


def nav(plan):
    return [(seq, it.x, it.y, it.z) for seq, it in enumerate(plan.mission.items) if it.command == mm.CMD_NAV_WAYPOINT]


def test_the_turn_model_is_the_measured_50_m_after_90_degrees():
    r = survey.min_turn_radius_m(1.5)
    assert r == pytest.approx(12.5)
    assert survey.turn_in_length_m(math.pi / 2, r) == pytest.approx(50.0)
    assert survey.turn_in_length_m(0.0, r) == 0.0
    worst = survey.max_turn_in_length_m(r)
    assert all(survey.turn_in_length_m(math.radians(d), r) <= worst + 1e-9 for d in range(0, 181))


def test_rectangle_lines_spacing_order_and_depth():
    plan = survey.plan_survey(RECT, 25.0, 8.0)
    assert plan.order == (0, 2, 4, 1, 3, 5)   # 25 m apart < 4 R: every second line
    easts = sorted(a[1] for a, _ in plan.lines)
    assert easts == pytest.approx([12.5, 37.5, 62.5, 87.5, 112.5, 137.5])
    for k, (a, b) in enumerate(plan.lines):
        assert a[1] == b[1] and {a[0], b[0]} == {0.0, 200.0}   # edge to edge
        assert (b[0] > a[0]) == (k % 2 == 0)                    # alternate directions
    assert all(z == 8.0 for *_, z in nav(plan))
    assert not mm.mission_problems(plan.mission, mm.MissionLimits())
    items = plan.mission.items
    for (s0, s1), (a, b) in zip(plan.survey_legs, plan.lines):
        assert (items[s0].x, items[s0].y) == pytest.approx(a) and (items[s1].x, items[s1].y) == pytest.approx(b)
    # wide spacing: no interleaving
    assert survey.plan_survey(RECT, 50.0, 8.0).order == (0, 1, 2)


def test_turns_between_lines_are_arcs_of_at_least_two_turn_radii_and_lines_have_lead_ins():
    plan = survey.plan_survey(RECT, 25.0, 5.0)
    r = plan.turn_radius_m
    pts = [(n, e) for _, n, e, _ in nav(plan)]
    turns = [survey._turn(b[0] - a[0], b[1] - a[1], c[0] - b[0], c[1] - b[1]) for a, b, c in zip(pts, pts[1:], pts[2:])]
    assert max(turns[1:]) <= math.radians(30.1)   # after the approach, no turn sharper than 30 degrees (cm rounding)
    items = plan.mission.items
    for k, (s0, s1) in enumerate(plan.survey_legs):
        before = (items[s0 - 1].x, items[s0 - 1].y)
        assert math.dist(before, (items[s0].x, items[s0].y)) >= (plan.approach_m if k == 0 else plan.lead_in_m) - 0.01
        if k + 1 < len(plan.survey_legs):   # the arc to the next line: a circle of >= 2 R
            nxt = plan.survey_legs[k + 1][0] - 1
            arc = [(items[j].x, items[j].y) for j in range(s1 + 1, nxt + 1)]
            centre_e = (arc[0][1] + arc[-1][1]) / 2
            centre_n = arc[0][0]
            radii = [math.dist(p, (centre_n, centre_e)) for p in arc]
            assert min(radii) >= 2 * r - 0.02 and max(radii) - min(radii) < 0.05
    assert plan.lead_in_m == pytest.approx(50.0) and plan.approach_m > 150.0
    assert survey.turn_warnings(plan.mission, mm.Origin()) == []


def test_few_lines_close_together_turn_on_a_wider_circle():
    plan = survey.plan_survey([(0, 0), (200, 0), (200, 25), (0, 25)], 12.5, 5.0)
    assert plan.order == (0, 1)                  # nothing to interleave with
    assert survey.turn_warnings(plan.mission, mm.Origin()) == []
    arc = [(it.x, it.y) for it in plan.mission.items[plan.survey_legs[0][1] + 1:plan.survey_legs[1][0]]]
    assert max(n for n, _ in arc) > 200 + plan.lead_in_m + 2 * plan.turn_radius_m   # bulges out (omega turn)


def test_a_lawnmower_without_lead_ins_is_warned_about():
    items = []
    for k in range(4):
        e = 25.0 * k
        ends = [(0.0, e), (200.0, e)] if k % 2 == 0 else [(200.0, e), (0.0, e)]
        items += [mm.waypoint(n, ee, 5) for n, ee in ends]
    warnings = survey.turn_warnings(mm.Mission(tuple(items)), mm.Origin())
    # each 25 m step across after a 90 degree turn is too short (the lines after it are long enough)
    assert len(warnings) == 3 and all("after a 90 degree turn" in w for w in warnings)
    assert warnings[0].startswith("item 2: leg of 25 m")


def test_repeat_is_a_do_jump_to_the_first_turn_in():
    plan = survey.plan_survey(RECT, 25.0, 5.0, speed_mps=1.2, repeat=3)
    items = plan.mission.items
    assert items[0].command == mm.CMD_DO_CHANGE_SPEED and items[0].param2 == 1.2
    jump = items[-1]
    assert jump.command == survey.CMD_DO_JUMP and (jump.param1, jump.param2) == (1.0, 2.0)
    assert plan.turn_radius_m == pytest.approx(10.0)
    assert plan.length_m > 3 * 6 * 200
    assert jump.param1 == 1.0 and items[1].command == mm.CMD_NAV_WAYPOINT   # the approach point


def test_heading_and_a_triangle():
    plan = survey.plan_survey([(0, 0), (100, 0), (0, 100)], 20.0, 5.0, heading_deg=90.0)
    for a, b in plan.lines:
        assert a[0] == pytest.approx(b[0])               # lines run east
        assert min(a[1], b[1]) == pytest.approx(0.0, abs=1e-6)
        assert max(a[1], b[1]) == pytest.approx(100.0 - a[0], abs=0.02)   # up to the hypotenuse
    assert len(plan.lines) == 5


@pytest.mark.parametrize("kw", [dict(spacing_m=0.0), dict(depth_m=-1.0), dict(repeat=0), dict(turn_radius_m=-1.0)])
def test_bad_input_is_refused(kw):
    args = dict(polygon=RECT, spacing_m=25.0, depth_m=5.0) | kw
    with pytest.raises(ValueError):
        survey.plan_survey(**args)


def test_the_fence_around_holds_the_pattern():
    from mission import fence as geofence

    plan = survey.plan_survey(RECT, 25.0, 5.0, repeat=2)
    fl = survey.fence_around(plan, 20.0)
    assert geofence.mission_problems(plan.mission, fl, mm.Origin()) == []
    assert geofence.mission_problems(plan.mission, survey.fence_around(plan, 0.0), mm.Origin()) == []


def test_turns_are_no_tighter_than_the_guidance_can_loiter():
    from autopilot.core.loiter import min_loiter_radius_m
    from autopilot.core.params import VehicleParams

    floor = min_loiter_radius_m(VehicleParams(), 1.5, survey.R_MAX_RADPS)
    assert survey.turn_circle_radius_m(1.5, 12.5) == 25.0 > floor
    # a turn radius given smaller than the vehicle's: the turns still fit the guidance's circle
    plan = survey.plan_survey(RECT, 25.0, 5.0, turn_radius_m=5.0)
    assert plan.order == (0, 2, 4, 1, 3, 5)   # 25 m apart < 2 x 20.6 m: interleaved still
    assert survey.turn_circle_radius_m(1.5, 5.0) == floor


def test_turn_points_carry_half_the_turn_radius_as_acceptance_and_line_points_the_default():
    plan = survey.plan_survey(RECT, 25.0, 5.0, repeat=2)
    items, r = plan.mission.items, plan.turn_radius_m
    on_line = set()
    for s0, s1 in plan.survey_legs:   # turn-in, start, end, run-out of each line
        on_line |= {s0 - 1, s0, s1, s1 + 1}
    turn = [seq for seq, *_ in nav(plan) if seq not in on_line]
    assert len(turn) == 5 * 5   # five half circles, five shaping points each
    assert all(items[s].param2 == pytest.approx(r / 2) for s in turn)
    assert all(items[s].param2 == 0.0 for s in on_line)   # the configured default (4 m)
    assert not mm.mission_problems(plan.mission, mm.MissionLimits())
