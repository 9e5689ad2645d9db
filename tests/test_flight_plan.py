"""The flight a mission plans (mission/flight_plan.py): points in flown order, length, planned time,
and the one path length ``auv-mission validate`` and ``survey`` print."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mission import formats
from mission import model as mm
from mission.flight_plan import TIME_MARGIN, TIME_MARGIN_S, planned_flight

BOX_POINTS = [(0, 0, 0), (50, 0, 5), (50, 60, 10), (-60, 60, 15), (-60, 0, 10), (0, 0, 0)]  # box.yaml, by hand


def tool(*args):
    exe = shutil.which("auv-mission", path=str(Path(sys.executable).parent))
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=60)


def test_the_box_flight_is_its_legs_at_its_speed():
    f = planned_flight(formats.load("mission/examples/box.yaml"))
    length = sum(math.dist(a, b) for a, b in zip(BOX_POINTS, BOX_POINTS[1:]))
    assert [p[:3] for p in f.points] == [tuple(map(float, p)) for p in BOX_POINTS]
    assert f.length_m == pytest.approx(length)
    assert f.time_s == pytest.approx(length / 1.5)
    assert f.run_limit_s() == pytest.approx(length / 1.5 * TIME_MARGIN + TIME_MARGIN_S)


def test_jumps_holds_speeds_and_loiters_count():
    wp = mm.waypoint
    held = mm.MissionItem(mm.CMD_NAV_WAYPOINT, mm.MAV_FRAME_LOCAL_NED, 20.0, 4.0, 0.0, math.nan, 0, 100, 0)
    jump = mm.MissionItem(mm.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, 1.0, 2.0)  # to item 1, twice more
    m = mm.mission_of([mm.change_speed(1.0), wp(100, 0, 0), held, jump])
    f = planned_flight(m)
    # 0 -> 100 N -> 100 E (held 20 s), then twice more from 100 E back to 100 N and on to 100 E
    side, diag = 100.0, math.hypot(100, 100)
    assert f.length_m == pytest.approx(side + 3 * diag + 2 * diag)
    assert f.time_s == pytest.approx(f.length_m / 1.0 + 3 * 20.0)
    turns = mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, mm.MAV_FRAME_LOCAL_NED, 2.0, 0, 10.0, 0, 0, 50, 0)
    f = planned_flight(mm.mission_of([turns]), loiter_speed_mps=lambda r: r / 20.0)  # 0.5 m/s on 10 m
    assert f.time_s == pytest.approx(50 / 1.5 + 2 * 2 * math.pi * 10 / 0.5)
    unlim = mm.MissionItem(mm.CMD_NAV_LOITER_UNLIM, mm.MAV_FRAME_LOCAL_NED, 0, 0, 10.0, 0, 0, 50, 0)
    assert planned_flight(mm.mission_of([unlim])).time_s == math.inf


def test_validate_and_survey_print_one_path_length(tmp_path):
    out = tmp_path / "s.yaml"
    made = tool("survey", "--polygon", "0,0 100,0 100,60 0,60", "--spacing", "20", "--depth", "5", "--repeat", "2",
                "-o", str(out))
    checked = tool("validate", str(out))
    assert made.returncode == 0 and checked.returncode == 0, made.stderr + checked.stderr
    lengths = [re.search(r"path (\d+) m \(from the origin, repeats and jumps flown\)", r.stdout) for r in (made, checked)]
    assert all(lengths), (made.stdout, checked.stdout)
    assert lengths[0].group(1) == lengths[1].group(1)  # they printed 2x apart: one counted the repeat
    assert int(lengths[0].group(1)) == round(planned_flight(formats.load(out)).length_m)
