"""Loss of navigation at depth: the default action brings the vehicle up, never to the pitch singularity."""

import itertools
import math

import pytest

from autopilot.core.allocation import achieved_tau
from autopilot.core.dynamics import PythonPlant
from autopilot.core.guidance import Waypoint
from autopilot.core.params import VehicleParams
from autopilot.daemon.config import load_config
from autopilot.daemon.navloss import BlindAscent, critical_speed
from autopilot.daemon.pilot import GroundInputs, Mode, Pilot, Request

DT = 0.01
DEEP_LEG = (Waypoint(400.0, 0.0, 40.0, 4.0, None, 1),)


def fly_then_lose_nav(cfg, fly_s=20.0, lost_s=120.0):
    """Cruise at 30-40 m, then the nav source freezes; returns (depth at loss, depths, pitches, outs)."""
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, (0.0, 0.0, 30.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0))
    inputs = GroundInputs(1, DEEP_LEG)
    depths, pitches, outs = [], [], []
    n_fly, n_lost = int(fly_s / DT), int(lost_s / DT)
    z_loss = None
    for k in range(n_fly + n_lost):
        lost = k >= n_fly
        if lost and z_loss is None:
            z_loss = plant.state[2]
        if not lost:
            frozen = plant.state
        # a frozen source: the same sample again and again, older each tick (detected after FS_NAV_TMO)
        age = 0.0 if not lost else (k - n_fly) * DT
        out = pilot.tick(k * DT, frozen, age, inputs, [Request("arm"), Request("start")] if k == 0 else ())
        if lost:
            depths.append(plant.state[2])
            pitches.append(plant.state[3])
            outs.append(out)
        plant.set_inputs(achieved_tau(cfg.actuators, out.thrusts, out.fins, u=plant.state[5]))
        plant.step(DT)
    return z_loss, depths, pitches, outs


def test_nav_loss_at_depth_with_the_default_action_comes_up():
    cfg = load_config()
    assert cfg.failsafe.nav_lost == "ascend"
    z_loss, depths, pitches, outs = fly_then_lose_nav(cfg)
    assert outs[-1].failsafe == "nav_lost" and outs[-1].armed
    assert max(abs(p) for p in pitches) < 0.9          # far from the 90 degree singularity
    assert max(depths) < z_loss + 3.0                   # the brake may dip it a little, no more
    assert depths[-1] < z_loss - 5.0, (z_loss, depths[-1])  # and it climbs
    # shallower at every later check: a climb, not a bounce
    checkpoints = depths[len(depths) // 3::len(depths) // 6]
    assert all(b < a for a, b in zip(checkpoints, checkpoints[1:])), checkpoints


def test_zero_stays_available_and_sends_nothing():
    cfg = load_config(overrides={"failsafe.nav_lost": "zero"})
    _, _, _, outs = fly_then_lose_nav(cfg, lost_s=2.0)
    assert outs[-1].failsafe == "nav_lost" and outs[-1].mode == Mode.FAILSAFE
    assert not any(outs[-1].thrusts) and not any(outs[-1].fins)


def test_nav_back_during_the_ascent_surfaces_under_control():
    cfg = load_config()
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, (0.0, 0.0, 30.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0))
    inputs = GroundInputs(1, DEEP_LEG)
    pilot.tick(0.0, plant.state, 0.0, inputs, [Request("arm"), Request("start")])
    out = pilot.tick(0.01, plant.state, 5.0, inputs)
    assert out.mode == Mode.FAILSAFE and any(out.thrusts)
    out = pilot.tick(0.02, plant.state, 0.0, inputs)
    assert out.mode == Mode.SURFACE and out.failsafe == "nav_lost"


def test_critical_speed_separates_stable_from_unstable():
    p = VehicleParams()
    u_c = critical_speed(p, 0.35)
    assert 0.3 < u_c < 0.45  # the Munk moment beats G = 69 N m above a walking pace


@pytest.mark.parametrize("scale", [0.7, 1.3])
def test_blind_ascent_tolerates_model_errors(scale):
    """The vehicle differs from the model by 30 % in heave mass, pitch inertia, damping and G."""
    model = VehicleParams()
    true = VehicleParams(**{k: v * scale if k in ("m33", "m55", "d33", "d55", "G") else v
                            for k, v in model.to_dict().items()})
    dt = 0.05
    for u0, th0, q0, w0 in itertools.product((0.5, 2.0), (-0.4, 0.4), (-0.05, 0.05), (-0.2, 0.2)):
        s0 = (0.0, 0.0, 60.0, th0, 0.0, u0, 0.0, w0, q0, 0.0)
        plant, ascent = PythonPlant(true, s0, max_step=dt), BlindAscent(model, s0, dt, 0.35, (12000.0, 9000.0, 9000.0))
        worst = 0.0
        for _ in range(int(150 / dt)):
            plant.set_inputs(ascent.step())
            plant.step(dt)
            worst = max(worst, abs(plant.state[3]))
        assert worst < 1.0 and plant.state[2] < 60.0 - 3.0, (u0, th0, q0, w0, worst, plant.state[2])
    assert math.isfinite(plant.state[2])
