"""Cross-track metrics along a survey's legs (autopilot/sim/survey_metrics.py, for SIL summary.json)."""

import math

import pytest

from autopilot.sim.survey_metrics import cross_track_errors, survey_legs, survey_summary
from mission import model as mm
from mission.survey import plan_survey

POLYGON = [(0, 0), (200, 0), (200, 150), (0, 150)]


def test_survey_legs_are_the_lines_over_the_polygon():
    plan = plan_survey(POLYGON, 25.0, 5.0, repeat=2)
    legs = survey_legs(plan.mission, mm.Origin())
    assert legs == [tuple(map(tuple, line)) for line in plan.lines]  # what the planner calls its survey legs
    assert len(legs) == 6


def test_a_route_with_turns_only_has_no_survey_legs():
    box = mm.Mission(tuple(mm.waypoint(n, e, 5) for n, e in [(0, 0), (50, 0), (50, 60), (0, 60), (0, 0)]))
    assert survey_legs(box, mm.Origin()) == [] and survey_summary(box, [(0, 0, 5)]) == {}


def test_cross_track_counts_the_samples_flown_along_the_legs_only():
    plan = plan_survey(POLYGON, 25.0, 5.0, repeat=2)
    track = [(100.0, 12.5 + 9.0), (50.0, 12.5 + 6.0)]  # an approach over the first line: not on it yet
    for _ in range(2):  # both passes: 0.3 m to the side along each line, 2 m off in the turns beyond
        for k, (a, b) in enumerate(plan.lines):
            off = 0.3 if k % 2 else -0.3
            for i in range(101):  # the last sample is on the end plane: the leg is over
                f = i / 100
                track.append((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]) + off))
            track.append((b[0] + math.copysign(5.0, b[0] - a[0]), b[1] + 2.0))
    errs = cross_track_errors(survey_legs(plan.mission, mm.Origin()), track)
    assert len(errs) == 2 * 6 * 100 and max(errs) == pytest.approx(0.3)
    s = survey_summary(plan.mission, track)
    assert s["survey_cross_track_rms_m"] == pytest.approx(0.3) and s["survey_legs"] == 6
