"""RETURN mode (a failsafe action, MAV_CMD_NAV_RETURN_TO_LAUNCH) goes where the mission's RTL item
goes: the rally point nearest the vehicle when rally points are stored, else the origin. The real
Pilot, controller, guidance and plant model."""

from __future__ import annotations

import math

from autopilot.core.allocation import achieved_tau
from autopilot.daemon.pilot import GroundInputs, Mode, Request
from mission import executor as mex
from mission import model as mm
from tests.test_fence_pilot import CFG, DT, box, fly, flight

RALLY = ((50.0, 20.0), (-60.0, 0.0))  #: from the origin: 53.9 m and 60 m away


def inputs_with_rally(points=RALLY, mission=mm.Mission(())) -> GroundInputs:
    """What the ground link offers with ``points`` (north, east) stored as the rally list."""
    rally = mm.mission_of([mm.MissionItem(mm.CMD_NAV_RALLY_POINT, mm.MAV_FRAME_LOCAL_NED, 0, 0, 0, 0, n, e, 0)
                           for n, e in points], mm.MISSION_TYPE_RALLY)
    plan = mex.compile_plan(mission, mm.MissionLimits(), CFG.guidance.cruise_speed_mps, rally=rally)
    return GroundInputs(plan=plan)


def track(pilot, plant, n, inputs, requests=()):
    """(north, east) of the vehicle and the output at each tick."""
    rows = []
    for k in range(n):
        state = plant.state
        out = pilot.tick(k * DT, state, 0.0, inputs, requests if k == 0 else ())
        rows.append(((state[0], state[1]), out))
        plant.set_inputs(achieved_tau(CFG.actuators, out.thrusts, out.fins))
        plant.step(DT)
    return rows


def test_return_mode_goes_to_the_nearest_rally_point():
    pilot, plant = flight(mm.Mission((), mm.MISSION_TYPE_FENCE))
    inputs = inputs_with_rally()
    rows = track(pilot, plant, 9000, inputs, [Request("arm"), Request("mode", Mode.RETURN)])
    assert "return to 50 N 20 E" in rows[0][1].events and rows[-1][1].mode == Mode.RETURN
    closest = min(math.dist(p, RALLY[0]) for p, _ in rows)
    assert closest < CFG.acceptance_radius_m + 1.0, closest
    assert math.dist(rows[-1][0], RALLY[0]) < 25.0 < math.dist(rows[-1][0], (0.0, 0.0))  # held there


def test_the_fence_failsafe_returns_to_the_rally_point_nearest_the_breach():
    pilot, plant = flight(box(30.0))  # the leg north to 60 m breaches at 30 m: (50, 20) is nearest
    inputs = inputs_with_rally(((50.0, 20.0), (0.0, 5.0)), mm.Mission((mm.waypoint(60.0, 0.0, 3.0),)))
    rows = fly(pilot, plant, 4000, inputs=inputs, requests=[Request("arm"), Request("start")])
    k = next(k for k, r in enumerate(rows) if r[1].failsafe is not None)
    assert rows[k][0] > 30.0 and rows[k][1].failsafe == "fence" and rows[k][1].mode == Mode.RETURN
    assert "return to 50 N 20 E" in rows[k][1].events


def test_without_rally_points_return_goes_to_the_origin():
    pilot, plant = flight(mm.Mission((), mm.MISSION_TYPE_FENCE))
    rows = fly(pilot, plant, 3, inputs=GroundInputs(), requests=[Request("arm"), Request("mode", Mode.RETURN)])
    assert "return to 0 N 0 E" in rows[0][1].events
