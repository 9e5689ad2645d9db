"""SIL: a survey from ``auv-mission survey`` flown by the unmodified daemon against the plant FMU.
Three lines 25 m apart (closer than 4 turn radii): flown 0, 2, 1, a half circle then an omega turn;
on every survey leg (polygon edge to edge) the vehicle is on its line: the turns are ones it can fly
and the lead-ins are long enough."""

from __future__ import annotations

import math

from autopilot.sim.sil import run_sil
from mission import formats
from mission import survey

POLYGON = [(0.0, 0.0), (100.0, 0.0), (100.0, 75.0), (0.0, 75.0)]


def cross_track(rows, a, b, start):
    """|cross-track| [m] of the samples between the line's two ends, from row ``start`` on; the row
    after the last one."""
    length = math.dist(a, b)
    u = ((b[0] - a[0]) / length, (b[1] - a[1]) / length)
    errs, k = [], start
    for k in range(start, len(rows)):
        n, e = rows[k][2][0], rows[k][2][1]
        s = (n - a[0]) * u[0] + (e - a[1]) * u[1]
        c = -(n - a[0]) * u[1] + (e - a[1]) * u[0]
        if 0.0 <= s <= length and abs(c) < 10.0:
            errs.append(abs(c))
        elif errs and s > length:
            break
    return errs, k


def test_a_survey_with_close_lines_is_flown_on_its_lines(tmp_path):
    plan = survey.plan_survey(POLYGON, 25.0, 5.0)
    assert plan.order == (0, 2, 1)
    path = tmp_path / "survey.yaml"
    formats.save(plan.mission, path)
    res = run_sil(mission=path, out=tmp_path / "run", duration=900.0, plot=False)
    assert res.summary["mission_complete"], res.summary
    rows = res.rows
    k = next(i for i, r in enumerate(rows) if r[2][0] < -100.0)  # past the approach point
    for a, b in plan.lines:
        errs, k = cross_track(rows, a, b, k)
        assert len(errs) > 100 * 50, (a, b, len(errs))           # the whole leg (100 m at 1.5 m/s, 100 Hz)
        rms = math.sqrt(sum(e * e for e in errs) / len(errs))
        assert rms < 0.2 and max(errs) < 1.0, (a, b, rms, max(errs))
    assert not any(r[5] for r in rows)
