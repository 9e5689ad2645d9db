"""The pilot's modes and failsafes, with the real controller, guidance and allocation (no I/O)."""

import math
from types import SimpleNamespace

import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.guidance import Waypoint
from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import Mode, Pilot, GroundInputs, Request, safe_commands

CFG = load_config()
DT = 0.01
WPS = (Waypoint(40, 0, 5, 4, None, 1), Waypoint(40, 50, 8, 4, None, 2))


def fly(pilot, plant, inputs, n, t0=0.0, requests=(), nav_age=0.0, state_fn=None, overrun=False):
    outs = []
    for k in range(n):
        state = plant.state if state_fn is None else state_fn(plant.state, k)
        out = pilot.tick(t0 + k * DT, state, nav_age, inputs, requests if k == 0 else (), overrun)
        outs.append(out)
        _check_commands(out)
        plant.set_inputs(_tau(out))
        plant.step(DT)
    return outs


def _tau(out):
    from autopilot.core.allocation import achieved_tau

    return achieved_tau(CFG.actuators, out.thrusts, out.fins)


def _check_commands(out):
    for v, t in zip(out.thrusts, CFG.actuators.thrusters):
        assert math.isfinite(v) and t.min_thrust <= v <= t.max_thrust


def armed_in_mission():
    pilot = Pilot(CFG)
    plant = PythonPlant(CFG.vehicle, (0.0,) * 10)
    inputs = GroundInputs(1, WPS)
    fly(pilot, plant, inputs, 1, requests=[Request("arm"), Request("start")])
    assert pilot.armed and pilot.mode == Mode.MISSION
    return pilot, plant, inputs


def test_idle_sends_zero_and_arming_needs_nav():
    pilot = Pilot(CFG)
    out = pilot.tick(0.0, None, math.inf, GroundInputs(), [Request("arm")])
    assert not out.armed and out.mode == Mode.IDLE and not any(out.thrusts)
    assert out.faults & 0x0001  # nav stale reported, no crash
    out = pilot.tick(0.01, (0.0,) * 10, 0.0, GroundInputs(), [Request("arm")])
    assert out.armed and out.mode == Mode.HOLD and "armed" in out.events


def test_mission_flies_and_reports_waypoints():
    pilot, plant, inputs = armed_in_mission()
    reached = []
    modes = []
    for out in fly(pilot, plant, inputs, 9000):
        reached += out.reached
        modes.append(out.mode)
    assert reached == [1, 2]
    assert pilot.mode == Mode.HOLD  # mission complete -> hold
    # flown in MISSION the whole way, then HOLD from the tick the last waypoint is reached on
    first_hold = modes.index(Mode.HOLD)
    assert set(modes[:first_hold]) == {Mode.MISSION} and set(modes[first_hold:]) == {Mode.HOLD}


@pytest.mark.parametrize("action, mode", [("zero", Mode.FAILSAFE), ("surface", Mode.FAILSAFE)])
def test_nav_stale_failsafe_within_one_tick(action, mode):
    cfg = load_config(overrides={"failsafe.nav_lost": action})
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, (0.0,) * 10)
    inputs = GroundInputs(1, WPS)
    fly(pilot, plant, inputs, 200, requests=[Request("arm"), Request("start")])
    out = pilot.tick(2.0, plant.state, cfg.failsafe.nav_timeout_s + 1e-6, inputs)
    assert out.failsafe == "nav_lost" and out.mode == mode  # no nav: nothing to steer with, zero
    assert not any(out.thrusts)


def test_limit_failsafe_surfaces_and_commands_stay_in_limits():
    cfg = load_config(overrides={"limits.max_depth_m": 3.0})
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, (0.0,) * 10)
    inputs = GroundInputs(1, WPS)
    outs = fly(pilot, plant, inputs, 6000, requests=[Request("arm"), Request("start")])
    first = next(i for i, o in enumerate(outs) if o.failsafe)
    assert outs[first].failsafe == "limit_exceeded" and outs[first].mode == Mode.SURFACE
    # the fault became detectable at the first tick deeper than 3 m: reaction within that tick
    deeper = next(i for i, o in enumerate(outs) if i > 0 and outs[i].faults & 0x0200)
    assert first == deeper
    # and the vehicle then comes up
    assert plant.state[2] < 3.0


def test_controller_refusal_is_a_failsafe_not_a_crash():
    """A NaN in the nav state (from any link) passes the limit checks; the controller refuses it."""
    pilot, plant, inputs = armed_in_mission()
    bad = lambda s, k: s[:4] + (float("nan"),) + s[5:] if k == 5 else s  # noqa: E731
    outs = fly(pilot, plant, inputs, 10, state_fn=bad)
    assert outs[4].failsafe is None
    assert outs[5].failsafe == "controller_error" and outs[5].mode == Mode.FAILSAFE
    assert outs[5].faults & 0x0100 and not any(outs[5].thrusts)
    assert all(not any(o.thrusts) for o in outs[5:])  # latched until the operator acts


def test_pitch_beyond_the_limit_is_a_limit_failsafe():
    pilot, plant, inputs = armed_in_mission()
    bad = lambda s, k: s[:3] + (1.2,) + s[4:] if k == 3 else s  # noqa: E731 - a pitch glitch
    outs = fly(pilot, plant, inputs, 5, state_fn=bad)
    assert outs[3].failsafe == "limit_exceeded" and outs[3].mode == Mode.SURFACE


def test_overrun_failsafe_after_the_configured_count():
    pilot, plant, inputs = armed_in_mission()
    n = pilot.config.loop.overrun_limit
    outs = fly(pilot, plant, inputs, n + 2, overrun=True)
    assert [o.failsafe for o in outs].index("overrun") == n - 1
    assert outs[-1].mode == Mode.HOLD


def test_gcs_lost_action_and_continue():
    pilot, plant, inputs = armed_in_mission()
    lost = GroundInputs(1, WPS, gcs_age_s=60.0)
    out = fly(pilot, plant, lost, 3)[-1]
    assert out.failsafe is None and out.mode == Mode.MISSION  # default: an AUV continues its mission
    cfg = load_config(overrides={"failsafe.gcs_lost": "return"})
    pilot2 = Pilot(cfg)
    fly(pilot2, plant, inputs, 1, requests=[Request("arm"), Request("start")])
    out = fly(pilot2, plant, lost, 1)[0]
    assert out.failsafe == "gcs_lost" and out.mode == Mode.RETURN


def test_guided_follows_setpoints_and_holds_when_they_stop():
    pilot = Pilot(CFG)
    plant = PythonPlant(CFG.vehicle, (0.0,) * 10)
    fly(pilot, plant, GroundInputs(), 1, requests=[Request("arm"), Request("mode", Mode.GUIDED)])
    assert pilot.mode == Mode.GUIDED
    sp = SimpleNamespace(north_m=20.0, east_m=10.0, depth_m=4.0, vn_mps=None, ve_mps=None, vd_mps=None,
                         yaw_rad=None)
    fly(pilot, plant, GroundInputs(setpoint=sp, setpoint_age_s=0.05), 9000)
    dists = []
    for _ in range(60):
        fly(pilot, plant, GroundInputs(setpoint=sp, setpoint_age_s=0.05), 100)
        dists.append(math.dist(plant.state[:3], (20.0, 10.0, 4.0)))
    # loitering on a steady circle around the target, at its depth (15 m set, ~20 m flown: the
    # underactuated vehicle side-slips outward in the turn)
    assert 12.0 < min(dists) and max(dists) < 25.0 and max(dists) - min(dists) < 2.0
    assert abs(plant.state[2] - 4.0) < 1.0
    out = fly(pilot, plant, GroundInputs(setpoint=sp, setpoint_age_s=5.0), 1)[0]
    assert out.failsafe == "setpoint_lost" and out.mode == Mode.HOLD


def test_disarm_always_returns_to_idle_and_zero():
    pilot, plant, inputs = armed_in_mission()
    out = fly(pilot, plant, inputs, 1, requests=[Request("disarm")])[0]
    assert out.mode == Mode.IDLE and not out.armed and not any(out.thrusts)


def test_safe_commands_clip_and_drop_non_finite():
    layout = CFG.actuators
    thr, _ = safe_commands(layout, [1e9, float("nan"), -1e9, 0.5, float("inf")], [])
    assert thr[0] == layout.thrusters[0].max_thrust and thr[1] == 0.0
    assert thr[2] == layout.thrusters[2].min_thrust and thr[3] == 0.5 and thr[4] == 0.0
