"""The geofence in flight, on the real Pilot (controller, guidance, allocation) and plant model: a
breach runs the configured failsafe action within two control periods, once; the operator can take
over outside; an exclusion zone counts; the fence is read from the stored list."""

from __future__ import annotations

import dataclasses

from autopilot.core.allocation import achieved_tau
from autopilot.core.dynamics import PythonPlant
from autopilot.core.guidance import Waypoint
from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import FAULT_LIMIT, GroundInputs, Mode, Pilot, Request
from mission import model as mm

CFG = load_config()
DT = 1.0 / CFG.loop.rate_hz
#: A leg north to 60 m: a "bad reference" that takes the vehicle out of a fence ending at 30 m.
OUT = GroundInputs(1, (Waypoint(60, 0, 3, 4, None, 0),))


def box(north_max: float, command: int = mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        south: float = -30.0, half_width: float = 30.0) -> mm.Mission:
    corners = [(south, -half_width), (north_max, -half_width), (north_max, half_width), (south, half_width)]
    return mm.mission_of([mm.MissionItem(command, mm.MAV_FRAME_LOCAL_NED, 4, 0, 0, 0, n, e, 0) for n, e in corners],
                         mm.MISSION_TYPE_FENCE)


def flight(fence: mm.Mission, config=CFG):
    pilot = Pilot(config)
    pilot.set_fence(fence)
    plant = PythonPlant(config.vehicle, (0.0,) * 10)
    return pilot, plant


def fly(pilot, plant, n, inputs=OUT, requests=(), t0=0.0):
    """(north at each tick, output of each tick)."""
    rows = []
    for k in range(n):
        state = plant.state
        out = pilot.tick(t0 + k * DT, state, 0.0, inputs, requests if k == 0 else ())
        rows.append((state[0], out))
        plant.set_inputs(achieved_tau(CFG.actuators, out.thrusts, out.fins))
        plant.step(DT)
    return rows


def first(rows, cond) -> int:
    return next(k for k, row in enumerate(rows) if cond(row))


def test_a_breach_runs_the_fence_action_within_two_control_periods():
    pilot, plant = flight(box(30.0))
    rows = fly(pilot, plant, 6000, requests=[Request("arm"), Request("start")])
    k_out = first(rows, lambda r: r[0] > 30.0)
    k_fs = first(rows, lambda r: r[1].failsafe is not None)
    assert 0 <= k_fs - k_out <= 2
    out = rows[k_fs][1]
    assert out.failsafe == "fence" and out.mode == Mode.RETURN and out.faults & FAULT_LIMIT
    assert any(e.startswith("fence breach: outside the inclusion polygon (fence items 0-3)") for e in out.events)
    assert all(r[1].mode == Mode.MISSION and r[1].failsafe is None for r in rows[:k_out])
    # once: the failsafe is not re-entered while the vehicle is still outside
    assert sum("failsafe fence: return" in e for r in rows for e in r[1].events) == 1


def test_no_fence_or_a_fence_it_stays_in_no_failsafe():
    for fence in (mm.Mission((), mm.MISSION_TYPE_FENCE), box(100.0)):
        pilot, plant = flight(fence)
        rows = fly(pilot, plant, 6000, requests=[Request("arm"), Request("start")])
        assert max(r[0] for r in rows) > 50.0
        assert all(r[1].failsafe is None for r in rows)


def test_the_configured_action_and_an_exclusion_zone():
    cfg = dataclasses.replace(CFG, failsafe=dataclasses.replace(CFG.failsafe, fence_action="surface"))
    pilot, plant = flight(box(80.0, mm.CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, south=40.0, half_width=10.0), cfg)
    rows = fly(pilot, plant, 6000, requests=[Request("arm"), Request("start")])
    k_in = first(rows, lambda r: r[0] > 40.0)
    k_fs = first(rows, lambda r: r[1].failsafe is not None)
    assert 0 <= k_fs - k_in <= 2 and rows[k_fs][1].mode == Mode.SURFACE
    assert any("inside the exclusion polygon" in e for e in rows[k_fs][1].events)


def test_the_operator_takes_over_outside_and_the_fence_rearms_inside():
    pilot, plant = flight(box(30.0))
    rows = fly(pilot, plant, 6000, requests=[Request("arm"), Request("start")])
    assert rows[-1][1].failsafe == "fence"
    # still outside: HOLD is obeyed (no new failsafe), the breach is still reported as a fault
    rows = fly(pilot, plant, 200, requests=[Request("mode", Mode.HOLD)], t0=60.0)
    assert rows[0][0] > 30.0 and all(r[1].mode == Mode.HOLD and r[1].failsafe is None for r in rows)
    assert rows[-1][1].faults & FAULT_LIMIT
    # RETURN brings it inside; once inside, the fence holds again: a new leg out trips it
    rows = fly(pilot, plant, 12000, requests=[Request("mode", Mode.RETURN)], t0=62.0)
    assert min(r[0] for r in rows) < 25.0 and all(r[1].failsafe is None for r in rows)
    rows = fly(pilot, plant, 8000, requests=[Request("start")], t0=200.0)
    assert any(r[1].failsafe == "fence" for r in rows)


def test_a_new_fence_list_replaces_the_old_one():
    pilot, plant = flight(box(30.0))
    pilot.set_fence(box(100.0))
    rows = fly(pilot, plant, 6000, requests=[Request("arm"), Request("start")])
    assert all(r[1].failsafe is None for r in rows)


def test_the_fence_action_is_configured_and_checked():
    import pytest

    from autopilot.core.params import ConfigError

    assert CFG.failsafe.fence_action == "return"
    assert load_config(overrides={"failsafe.fence_action": "surface"}).failsafe.fence_action == "surface"
    with pytest.raises(ConfigError, match="failsafe.fence_action: expected one of"):
        load_config(overrides={"failsafe.fence_action": "ascend"})


def test_armed_outside_the_fence_the_action_runs_at_once():
    pilot, plant = flight(box(30.0, south=10.0))   # the vehicle starts at the origin, south of the fence
    rows = fly(pilot, plant, 3, inputs=GroundInputs(), requests=[Request("arm")])
    assert rows[0][1].failsafe == "fence" and rows[0][1].mode == Mode.RETURN
