"""The pilot's guidance interface (autopilot/daemon/guidance.py): a plan or a target in, a reference
and the mission's progress out. The vehicle here is the reference itself (a perfect tracker), so
what is asserted is the interface's bookkeeping: items reached in order and once, the end of a plan,
a target replacing a plan, the reference standing still until it is stepped."""

from __future__ import annotations

import math

import pytest

from autopilot.core.guidance import GuidanceSettings
from autopilot.core.params import VehicleParams
from autopilot.daemon.guidance import HOLD, GoTo, Guidance, PositionTarget, VelocityTarget
from mission import executor as mex
from mission import model as mm

DT = 0.01
START = (0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


def guidance() -> Guidance:
    g = Guidance(VehicleParams(), DT, GuidanceSettings)
    g.start(START)
    return g


def plan_of(*items) -> mex.MissionPlan:
    m = mm.Mission(tuple(items))
    mm.validate_mission(m, mm.MissionLimits())
    return mex.compile_plan(m, mm.MissionLimits(), 1.5)


def fly(g: Guidance, seconds: float, t0: float = 0.0):
    """Step ``g`` with its own reference as the vehicle; every MissionStep and the last time."""
    steps, t = [], t0
    for _ in range(int(round(seconds / DT))):
        t += DT
        nav = g.reference().sd
        steps.append(g.step(nav, t))
    return steps, t


def test_a_plan_goes_in_and_its_items_come_out_reached_in_order_then_it_holds():
    g = guidance()
    plan = g.set_plan(plan_of(mm.waypoint(60, 0, 5, 4), mm.waypoint(60, 60, 5, 4), mm.waypoint(0, 60, 5, 4)),
                      None, START)
    assert len(plan.steps) == 3 and g.current_seq == 0
    steps, _ = fly(g, 200.0)
    reached = [s for st in steps if st is not None for s in st.reached]
    assert reached == [0, 1, 2]
    finished = [k for k, st in enumerate(steps) if st is not None and st.finished]
    assert len(finished) == 1 and finished[0] == max(k for k, st in enumerate(steps) if st is not None)
    assert steps[finished[0]].progress.state == "complete"
    assert all(st is None for st in steps[finished[0] + 1:])  # no plan any more: it holds
    assert g.current_seq is None and g.flown.finished


def test_plain_waypoints_without_a_plan_are_flown_as_one():
    from autopilot.core.guidance import Waypoint

    g = guidance()
    plan = g.set_plan(None, None, START, (Waypoint(40, 0, 5, 4, None, 7), Waypoint(40, 40, 5, 4, 1.0, 8)))
    assert [s.seq for s in plan.steps] == [7, 8, 8]  # the second waypoint's speed is a DO_CHANGE_SPEED
    steps, _ = fly(g, 150.0)
    assert [s for st in steps if st is not None for s in st.reached] == [7, 8]


def test_the_reference_stands_still_until_it_is_stepped():
    g = guidance()
    g.set_target(GoTo((50.0, 0.0, 5.0), 4.0), START)
    a, b = g.reference(), g.reference()
    assert a.sd == b.sd  # the controller refused it: nothing moves on
    g.step(a.sd, DT)
    assert g.reference().sd[0] > a.sd[0]


@pytest.mark.parametrize("target", [HOLD, GoTo((30.0, 30.0, 0.0), 4.0), PositionTarget(20.0, -10.0, 5.0, 4.0, 1.0),
                                    VelocityTarget(0.0, 1.2, 0.0)])
def test_a_target_replaces_the_plan(target):
    g = guidance()
    g.set_plan(plan_of(mm.waypoint(200, 0, 5, 4)), None, START)
    assert g.step(g.reference().sd, DT) is not None
    g.set_target(target, g.reference().sd)
    assert g.current_seq is None and g.step(g.reference().sd, 2 * DT) is None


def test_a_velocity_target_is_flown_as_its_course():
    g = guidance()
    g.set_target(VelocityTarget(0.0, 1.2, 0.0), START)
    fly(g, 60.0)
    sd = g.reference().sd
    course = sd[4] + math.atan2(sd[6], sd[5])
    assert math.degrees(course) == pytest.approx(90.0, abs=2.0)


def test_a_loiter_item_is_handed_to_the_waypoint_guidance_and_reached_after_its_turn():
    g = guidance()
    g.set_plan(plan_of(mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, mm.MAV_FRAME_LOCAL_NED, 1, 0, 25, 0, 60, 0, 5)),
               None, START)
    steps, t = fly(g, 60.0)
    assert g.flown._loiter.radius_m == pytest.approx(25.0) and g.flown._loiter.centre == (60.0, 0.0, 5.0)
    more, _ = fly(g, 340.0, t)
    steps += more
    done = [k for k, st in enumerate(steps) if st is not None and st.reached == [0]]
    assert len(done) == 1 and steps[done[0]].finished
    events = [e for st in steps[:done[0] + 1] for e in st.events]
    assert "item 0: loiter on 25 m" in events and "item 0 reached" in events


def test_a_reference_scenario_gives_way_to_the_waypoint_guidance_at_the_vehicle():
    from autopilot.world.scenarios import get_scenario

    g = guidance()
    g.set_reference(get_scenario("paper").make_reference(max_step=DT))
    fly(g, 5.0)
    here = (12.0, -3.0, 6.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0)
    g.set_target(HOLD, here)
    assert g.reference().sd[:3] == pytest.approx(here[:3])
