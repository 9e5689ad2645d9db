"""mission/survey.py: the lawnmower's lines cover the polygon, every turn onto a survey line ends
inside its lead-in, repeats are a DO_JUMP, and validate's turn warning catches a pattern without
lead-ins."""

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


def test_rectangle_lines_spacing_directions_and_depth():
    plan = survey.plan_survey(RECT, 25.0, 8.0)
    assert len(plan.lines) == 6
    easts = [a[1] for a, _ in plan.lines]
    assert easts == pytest.approx([12.5, 37.5, 62.5, 87.5, 112.5, 137.5])
    for k, (a, b) in enumerate(plan.lines):
        assert a[1] == b[1] and {a[0], b[0]} == {0.0, 200.0}   # edge to edge
        assert (b[0] > a[0]) == (k % 2 == 0)                    # alternate directions
    assert all(z == 8.0 for *_, z in nav(plan))
    assert not mm.mission_problems(plan.mission, mm.MissionLimits())
    # the survey legs are the items between the line's start and end
    items = plan.mission.items
    for (s0, s1), (a, b) in zip(plan.survey_legs, plan.lines):
        assert (items[s0].x, items[s0].y) == pytest.approx(a) and (items[s1].x, items[s1].y) == pytest.approx(b)


def test_every_turn_onto_a_survey_line_ends_inside_its_lead_in():
    plan = survey.plan_survey(RECT, 25.0, 5.0)
    pts = [(n, e) for _, n, e, _ in nav(plan)]
    r = plan.turn_radius_m
    assert plan.lead_in_m > 50.0 and plan.run_out_m >= 4.0
    for k in range(1, len(plan.lines)):
        runout, turn_in, start = pts[4 * k - 1], pts[4 * k], pts[4 * k + 1]
        delta = survey._turn(turn_in[0] - runout[0], turn_in[1] - runout[1],
                             start[0] - turn_in[0], start[1] - turn_in[1])
        assert delta > math.radians(120)     # a large turn, and it fits inside the lead-in
        assert survey.turn_in_length_m(delta, r) <= math.dist(turn_in, start) + 1e-6
    assert survey.turn_warnings(plan.mission, mm.Origin()) == []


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
