"""Mission executor (mission/executor.py): holds, loiters, delays, jumps, RTL, resume, pass radius.

A small kinematic vehicle follows the executor's commands exactly (straight at the commanded speed
to a leg's point, onto a loiter circle then around it at the commanded speed): what is tested is the
executor's bookkeeping (when an item completes, which comes next), not the guidance.
"""

from __future__ import annotations

import math

import pytest

from mission import executor as ex
from mission import model as mm

LIM = mm.MissionLimits(default_acceptance_m=4.0, min_loiter_radius_m=4.2)
DT = 0.1


def min_radius(speed_mps: float) -> float:
    return 13.74 * speed_mps  # the default vehicle's steady-turn radius per m/s (autopilot.core.loiter)


class KinematicVehicle:
    def __init__(self, pos=(0.0, 0.0, 0.0)):
        self.pos = list(pos)
        self.cmd = None

    def step(self) -> None:
        c = self.cmd
        if isinstance(c, ex.Leg):
            self._toward(c.points[0][:3], c.speed_mps * DT)
        elif isinstance(c, ex.Loiter):
            cn, ce, cd = c.centre
            d = math.hypot(self.pos[0] - cn, self.pos[1] - ce)
            if abs(d - c.radius_m) > 0.05 * c.radius_m:
                b = math.atan2(self.pos[1] - ce, self.pos[0] - cn) if d > 1e-6 else 0.0
                self._toward((cn + c.radius_m * math.cos(b), ce + c.radius_m * math.sin(b), cd), c.speed_mps * DT)
            else:
                b = math.atan2(self.pos[1] - ce, self.pos[0] - cn)
                b += (1 if c.clockwise else -1) * c.speed_mps * DT / c.radius_m
                self.pos = [cn + c.radius_m * math.cos(b), ce + c.radius_m * math.sin(b), cd]

    def _toward(self, p, step) -> None:
        d = math.dist(self.pos, p)
        if d <= step:
            self.pos = list(p)
        else:
            self.pos = [a + (b - a) * step / d for a, b in zip(self.pos, p)]


def fly(items, seconds=2000.0, rally=None, plan_edit=None, start=(0.0, 0.0, 0.0)):
    """Fly a mission; returns (executor, [(time, seq reached)], commands, positions by time)."""
    m = mm.mission_of(items)
    mm.validate_mission(m, LIM)
    plan = ex.compile_plan(m, LIM, 1.5, rally=rally)
    if plan_edit is not None:
        plan = plan_edit(plan)
    e = ex.MissionExecutor(plan, min_radius)
    v = KinematicVehicle(start)
    reached, commands, track = [], [], []
    e.events_seen = []  # every event, in order (what the pilot sends as STATUSTEXT)
    t = 0.0
    while t < seconds and not e.finished:
        u = e.update(t, v.pos)
        e.events_seen += u.events
        if u.command is not None:
            v.cmd = u.command
            commands.append((t, u.command))
        reached += [(t, s) for s in u.reached]
        track.append((t, tuple(v.pos)))
        v.step()
        t += DT
    return e, reached, commands, track


def wp(n, e, d=5.0, acc=0.0, hold=0.0, pass_m=0.0):
    return mm.MissionItem(mm.CMD_NAV_WAYPOINT, mm.MAV_FRAME_LOCAL_NED, hold, acc, pass_m, math.nan, n, e, d)


def test_plain_waypoints_each_reached_in_order():
    e, reached, _, _ = fly([wp(0, 50), wp(50, 50), wp(50, 0)])
    assert [s for _, s in reached] == [0, 1, 2] and e.finished


def test_hold_time_circles_inside_acceptance_for_the_hold():
    e, reached, commands, track = fly([wp(0, 40, acc=8.0, hold=20.0), wp(40, 40)])
    loiter = [c for _, c in commands if isinstance(c, ex.Loiter)]
    assert len(loiter) == 1
    c = loiter[0]
    assert c.radius_m == pytest.approx(8.0 / mm.HOLD_MARGIN)
    assert min_radius(c.speed_mps) <= c.radius_m + 1e-9  # flown no faster than the circle allows
    t_loiter = next(t for t, c in commands if isinstance(c, ex.Loiter))
    t_done = next(t for t, s in reached if s == 0)
    # the clock runs from when the vehicle is on the circle inside the radius: at least 20 s after the loiter
    assert 20.0 <= t_done - t_loiter < 30.0
    on = [p for t, p in track if t_loiter + 3.0 <= t <= t_done]
    assert max(math.hypot(p[0], p[1] - 40) for p in on) <= 8.0
    assert [s for _, s in reached] == [0, 1]


def test_a_hold_tighter_than_the_vehicle_circles_is_accepted_and_held_on_its_tightest_circle():
    item = wp(0, 40, acc=0.5, hold=5.0)
    mm.validate_mission(mm.mission_of([item]), LIM)  # refused whole before (INVALID_PARAM2)
    e, reached, commands, track = fly([item])
    hold = next(c for _, c in commands if isinstance(c, ex.Loiter))
    assert hold.radius_m == pytest.approx(min_radius(0.3))  # the tightest circle, at the lowest speed
    assert any("hold circle 4.1 m > radius 0.5 m" in ev for ev in e.events_seen)
    assert [s for _, s in reached] == [0]


def test_hold_with_default_acceptance_is_widened_to_what_can_be_held():
    plan = ex.compile_plan(mm.mission_of([wp(0, 40, acc=0.0, hold=5.0)]), LIM, 1.5)
    assert plan.steps[0].acceptance_m == pytest.approx(LIM.min_hold_acceptance_m)


@pytest.mark.parametrize("turns", [1.0, 2.0])
def test_loiter_turns_counted(turns):
    item = mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, 1, turns, 0, -20.0, 0, 0, 60, 5)
    e, reached, commands, track = fly([item, wp(0, 0)])
    c = next(c for _, c in commands if isinstance(c, ex.Loiter))
    assert c.radius_m == 20.0 and c.clockwise is False  # negative radius: counter-clockwise
    t_done = next(t for t, s in reached if s == 0)
    t_on = next(t for t, p in track if abs(math.hypot(p[0], p[1] - 60) - 20) <= 4.0)
    period = 2 * math.pi * 20.0 / c.speed_mps
    assert t_done - t_on == pytest.approx(turns * period, rel=0.03)


def test_loiter_time_counted_from_on_the_circle():
    item = mm.MissionItem(mm.CMD_NAV_LOITER_TIME, 1, 30.0, 0, 0.0, 0, 0, 60, 5)
    e, reached, commands, track = fly([item])
    c = next(c for _, c in commands if isinstance(c, ex.Loiter))
    assert c.radius_m == 15.0 and c.clockwise  # 0: the configured radius, clockwise
    t_on = next(t for t, p in track if abs(math.hypot(p[0], p[1] - 60) - 15) <= 3.0)
    assert reached[0][0] - t_on == pytest.approx(30.0, abs=2 * DT)


def test_loiter_unlimited_never_completes():
    item = mm.MissionItem(mm.CMD_NAV_LOITER_UNLIM, 1, 0, 0, 20.0, 0, 0, 60, 5)
    e, reached, _, _ = fly([item, wp(0, 0)], seconds=600.0)
    assert reached == [] and not e.finished and e.current_seq == 0


def test_delay_waits_then_reached():
    delay = mm.MissionItem(mm.CMD_NAV_DELAY, 2, 12.0)
    e, reached, commands, _ = fly([wp(0, 20), delay, wp(0, 40)])
    t0 = next(t for t, s in reached if s == 0)
    t1 = next(t for t, s in reached if s == 1)
    assert t1 - t0 == pytest.approx(12.0, abs=2 * DT)
    assert any(isinstance(c, ex.HoldHere) for _, c in commands)
    assert [s for _, s in reached] == [0, 1, 2]


def test_jump_repeat_counts():
    jump = mm.MissionItem(mm.CMD_DO_JUMP, 2, 0, 2)  # back to item 0, twice: the loop is flown 3 times
    e, reached, _, _ = fly([wp(0, 30), wp(30, 30), jump, wp(30, 60)])
    assert [s for _, s in reached] == [0, 1, 0, 1, 0, 1, 3]
    assert e.jumps == {2: 2} and e.progress().jumps == ((2, 2),) and e.progress().state == "complete"


def test_resume_keeps_the_jump_counters():
    items = [wp(0, 30), wp(30, 30), mm.MissionItem(mm.CMD_DO_JUMP, 2, 0, 2), wp(30, 60)]

    def resumed(plan):  # as persisted after the second pass started: at item 1 with one jump made
        from dataclasses import replace
        return replace(plan, start_seq=1, start_jumps=((2, 1),))

    e, reached, _, _ = fly(items, plan_edit=resumed)
    assert [s for _, s in reached] == [1, 0, 1, 3]


def test_change_speed_applies_to_following_legs_and_after_a_jump():
    items = [mm.change_speed(0.8), wp(0, 30), mm.change_speed(1.2), wp(30, 30), mm.MissionItem(mm.CMD_DO_JUMP, 2, 1, 1)]
    _, _, commands, _ = fly(items)
    speeds = [c.speed_mps for _, c in commands if isinstance(c, ex.Leg)]
    assert speeds == [0.8, 1.2, 0.8, 1.2]


def test_rtl_goes_to_the_nearest_rally_point():
    rally = mm.mission_of([mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0, 100, 0, 0),
                           mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 1, 0, 0, 0, 0, 0, 90, 0)], mm.MISSION_TYPE_RALLY)
    e, reached, commands, track = fly([wp(0, 60), mm.return_to_launch()], rally=rally)
    leg = [c for _, c in commands if isinstance(c, ex.Leg)][-1]
    assert leg.points[0][:3] == (0.0, 90.0, 0.0)  # 30 m from (0, 60), the other is 117 m away
    assert [s for _, s in reached] == [0, 1] and math.dist(track[-1][1], (0, 90, 0)) <= 4.0


def test_rtl_without_rally_points_goes_to_the_origin():
    _, _, commands, _ = fly([wp(0, 60), mm.return_to_launch()])
    assert [c for _, c in commands if isinstance(c, ex.Leg)][-1].points[0][:3] == (0.0, 0.0, 0.0)


def test_pass_radius_flies_beside_the_point():
    # leg north from (0, 0): a positive (clockwise) pass radius keeps the point on the right: 10 m west
    e, reached, commands, track = fly([wp(0, 0, 5), wp(60, 0, 5, pass_m=10.0), wp(120, 0, 5)])
    legs = [c for _, c in commands if isinstance(c, ex.Leg)]
    assert legs[1].points[0][:3] == pytest.approx((60.0, -10.0, 5.0))
    assert [s for _, s in reached] == [0, 1, 2]


def test_missed_waypoint_is_not_reported_reached():
    e = ex.MissionExecutor(ex.compile_plan(mm.mission_of([wp(0, 0), wp(0, 50), wp(0, 100)]), LIM, 1.5), min_radius)
    assert e.update(0.0, (0, 0, 5)).reached == [0]
    u = e.update(1.0, (10.0, 55.0, 5.0))  # beyond item 1's plane, 11 m beside it
    assert u.reached == [] and u.current_seq == 2 and any("missed" in ev for ev in u.events)


def test_progress_round_trips_through_json():
    p = ex.Progress("abc", 3, ((2, 1), (7, 4)), "active")
    assert ex.Progress.from_json(p.to_json()) == p
    with pytest.raises(ValueError):
        ex.Progress.from_json({**p.to_json(), "state": "bogus"})


@pytest.mark.parametrize("item, result, field", [
    (wp(0, 40, hold=math.inf), mm.INVALID_PARAM1, "param1"),
    (wp(0, 40, pass_m=math.inf), mm.INVALID_PARAM3, "param3"),
    (mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, 1, 0.0, 0, 20, 0, 0, 60, 5), mm.INVALID_PARAM1, "param1"),
    (mm.MissionItem(mm.CMD_NAV_LOITER_TURNS, 1, 2.0, 0, 2.0, 0, 0, 60, 5), mm.INVALID_PARAM3, "param3"),
    (mm.MissionItem(mm.CMD_NAV_LOITER_TIME, 1, -5.0, 0, 20, 0, 0, 60, 5), mm.INVALID_PARAM1, "param1"),
    (mm.MissionItem(mm.CMD_NAV_LOITER_UNLIM, 1, 0, 0, 20, 0, 0, 60, -3), mm.INVALID_PARAM7, "depth"),
    (mm.MissionItem(mm.CMD_NAV_DELAY, 2, -1.0, 10, 0, 0), mm.INVALID_PARAM1, "time-of-day"),
    (mm.MissionItem(mm.CMD_DO_JUMP, 2, 7.0, 1), mm.INVALID_PARAM1, "jump target 7"),
    (mm.MissionItem(mm.CMD_DO_JUMP, 2, 1.0, 1), mm.INVALID_PARAM1, "itself"),
    (mm.MissionItem(mm.CMD_DO_JUMP, 2, 0.0, -3), mm.INVALID_PARAM2, "param2 repeat"),
])
def test_refused_items_name_field_and_reason(item, result, field):
    m = mm.mission_of([wp(0, 0), item])
    with pytest.raises(mm.ValidationError) as ei:
        mm.validate_mission(m, LIM)
    err = ei.value
    assert err.result == result and err.seq == 1
    text = str(err)
    assert text.startswith("item 1: ")
    assert field in text if field != "itself" else "no such other item" in text
    assert len(f"item 1: {err.args[0]}") <= 50  # the whole reason fits a STATUSTEXT


def test_jump_loop_without_navigation_refused():
    m = mm.mission_of([wp(0, 0), mm.change_speed(1.0), mm.MissionItem(mm.CMD_DO_JUMP, 2, 1, 3)])
    with pytest.raises(mm.ValidationError, match="has no navigation item"):
        mm.validate_mission(m, LIM)
