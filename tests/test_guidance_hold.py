"""Holding, loiters and GUIDED setpoints (issue 12 part 5), asserted from time series.

The closed-loop tests fly the real pilot (guidance, controller, allocation) on the Python plant; the
guidance-only tests fly the virtual vehicle alone and feed its position back as the vehicle's.
"""

import math
from types import SimpleNamespace

import pytest

from autopilot.core.allocation import achieved_tau
from autopilot.core.dynamics import PythonPlant
from autopilot.core.guidance import GuidanceSettings, Waypoint, WaypointGuidance
from autopilot.core.loiter import steady_turn_radius_m
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import GroundInputs, Mode, Pilot, Request

CFG = load_config()
DT = 0.01
RADIUS = CFG.guidance.loiter_radius_m
START = (0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def fly(pilot, plant, inputs, seconds, requests=(), each=None, current=(0.0, 0.0, 0.0)):
    for k in range(int(round(seconds / DT))):
        out = pilot.tick(pilot._time + DT, plant.state, 0.0, inputs, requests if k == 0 else ())
        plant.set_inputs(achieved_tau(CFG.actuators, out.thrusts, out.fins), current)
        plant.step(DT)
        if each is not None:
            each(out)


def setpoint(north=None, east=None, depth=None, vn=None, ve=None, yaw=None):
    return SimpleNamespace(north_m=north, east_m=east, depth_m=depth, vn_mps=vn, ve_mps=ve,
                           vd_mps=0.0 if vn is not None else None, yaw_rad=yaw)


def distances_while(pilot, plant, inputs, seconds, centre):
    out = []
    fly(pilot, plant, inputs, seconds, each=lambda _o: out.append(math.dist(plant.state[:2], centre[:2])))
    return out


def assert_held(dists, what):
    """Never beyond the radius + 20 % after the first 20 s, and settled on the circle at the end."""
    after = dists[int(20.0 / DT):]
    assert max(after) <= 1.2 * RADIUS, f"{what}: {max(after):.2f} m from the hold point (radius {RADIUS} m)"
    last = dists[-int(20.0 / DT):]
    assert max(abs(d - RADIUS) for d in last) < 0.5, f"{what}: not settled ({min(last):.2f}..{max(last):.2f} m)"


def guided_pilot():
    pilot = Pilot(CFG)
    plant = PythonPlant(CFG.vehicle, START)
    fly(pilot, plant, GroundInputs(), DT, requests=[Request("arm"), Request("mode", Mode.GUIDED)])
    assert pilot.mode == Mode.GUIDED
    return pilot, plant


def ground_course_deg(state):
    psi, u, v = state[4], state[5], state[6]
    return math.degrees(math.atan2(u * math.sin(psi) + v * math.cos(psi), u * math.cos(psi) - v * math.sin(psi)))


# --- closed loop: pilot + plant ----------------------------------------------------------------------
def test_hold_after_a_mission_stays_on_the_loiter_circle():
    pilot = Pilot(CFG)
    plant = PythonPlant(CFG.vehicle, START)
    inputs = GroundInputs(1, (Waypoint(40, 0, 5, 4, None, 1), Waypoint(40, 50, 8, 4, None, 2)))
    fly(pilot, plant, inputs, DT, requests=[Request("arm"), Request("start")])
    for _ in range(300):
        if pilot.mode != Mode.MISSION:
            break
        fly(pilot, plant, inputs, 1.0)
    assert pilot.mode == Mode.HOLD
    centre = pilot.guidance.flown._loiter.centre  # the last waypoint, or where the reference was (hold())
    assert math.dist(centre, (40, 50, 8)) < 5.0
    assert_held(distances_while(pilot, plant, inputs, 90.0, centre), "after the mission")
    assert abs(plant.state[2] - 8.0) < 0.5


def test_hold_after_a_guided_stream_stops_in_a_turn():
    """The stream stops while the vehicle turns hard with a 40 degree sideslip: the worst entry."""
    pilot, plant = guided_pilot()
    target = setpoint(60.0, 30.0, 6.0)
    fly(pilot, plant, GroundInputs(setpoint=target, setpoint_age_s=0.05), 150.0)
    turn = setpoint(vn=1.2, ve=0.5)
    fly(pilot, plant, GroundInputs(setpoint=turn, setpoint_age_s=0.05), 30.0)
    assert abs(pilot.guidance.flown.vehicle.sd[9]) > 0.05  # still turning when the stream stops
    lost = GroundInputs(setpoint=turn, setpoint_age_s=5.0)
    fly(pilot, plant, lost, DT)
    assert pilot.mode == Mode.HOLD and pilot.failsafe == "setpoint_lost"
    assert_held(distances_while(pilot, plant, lost, 90.0, pilot.guidance.flown._loiter.centre), "after the stream")


def test_position_setpoint_is_approached_to_the_configured_distance_then_circled():
    cfg = load_config(overrides={"guidance.approach_distance_m": 0.5})
    pilot = Pilot(cfg)
    plant = PythonPlant(cfg.vehicle, START)
    fly(pilot, plant, GroundInputs(), DT, requests=[Request("arm"), Request("mode", Mode.GUIDED)])
    target = (60.0, -30.0, 6.0)
    inputs = GroundInputs(setpoint=setpoint(*target), setpoint_age_s=0.05)
    dists = distances_while(pilot, plant, inputs, 90.0, target)  # horizontal; the depth is reached first
    assert min(dists) <= 0.5
    assert pilot.guidance.flown.finished  # the reference has switched to the circle
    assert_held(distances_while(pilot, plant, inputs, 80.0, target), "about the setpoint")


NO_CURRENT = (0.0, 0.0, 0.0)


@pytest.mark.parametrize("vn, ve, current, yaw", [(0.0, -1.2, NO_CURRENT, None), (1.2, 0.4, NO_CURRENT, None),
                                                   (0.0, -1.2, (0.3, 0.0, 0.0), None), (0.0, -1.2, NO_CURRENT, 0.0)])
def test_velocity_setpoint_is_flown_as_a_course_over_ground(vn, ve, current, yaw):
    """From a steady course north. A 90 degree change takes what GUI_R_MAX allows (13 s at 0.12
    rad/s, more for the sideslip): the ground track (from the true positions, so a current counts)
    is within 5 degrees 10 s after that, and stays. A yaw beside the velocity (MAVSDK's
    VelocityNedYaw always sends one) does not bend it."""
    pilot, plant = guided_pilot()
    fly(pilot, plant, GroundInputs(setpoint=setpoint(vn=1.5, ve=0.0), setpoint_age_s=0.05), 30.0)
    want = math.degrees(math.atan2(ve, vn))
    errors, last = [], [plant.state[:2]]

    def track(_out):
        n, e = plant.state[:2]
        errors.append(abs((math.degrees(math.atan2(e - last[0][1], n - last[0][0])) - want + 180.0) % 360.0 - 180.0))
        last[0] = (n, e)

    inputs = GroundInputs(setpoint=setpoint(vn=vn, ve=ve, yaw=yaw), setpoint_age_s=0.05)
    for _ in range(60):
        fly(pilot, plant, inputs, 1.0, each=track, current=current)
    turn_s = math.radians(abs(want)) / CFG.guidance.r_max_radps
    settled = errors[int((turn_s + 10.0) / DT):]
    assert max(settled) < 5.0, f"track {max(settled):.1f} degrees off"
    assert max(errors[-int(20.0 / DT):]) < 2.0
    assert errors[0] > 10.0  # the check could fail: the track started off the command
    # without a current the ground velocity is the state's u, v, psi turned to NED (the brief's definition)
    if current == NO_CURRENT:
        assert abs(ground_course_deg(plant.state) - want) < 2.0


# --- guidance alone ----------------------------------------------------------------------------------
def loitering_reference(**kw):
    g = WaypointGuidance(VehicleParams(), (0.0, 0.0, 5.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0),
                         settings=GuidanceSettings(**kw), max_step=0.01)
    return g


def fly_reference(g, seconds, track=True):
    dists = []
    for _ in range(int(round(seconds / 0.1))):
        g.step(0.1)
        if track:
            g.update_vehicle_progress(g.vehicle.sd[:3])
        dists.append(g.vehicle.sd[:2])
    return dists


def test_min_loiter_radius_is_the_models_steady_turn_with_margin():
    g = loitering_reference()
    p = g.vehicle.params
    # the reference held at a constant yaw rate settles on the circle the formula gives
    g.law.speed_mps, g.law.yaw_rate_radps = 1.0, 0.09
    v = g.vehicle
    for _ in range(1500):
        v.advance(0.1)
    pts = []
    for _ in range(int(2 * math.pi / 0.09 / 0.1)):
        v.advance(0.1)
        pts.append(v.sd[:2])
    n0, e0 = sum(q[0] for q in pts) / len(pts), sum(q[1] for q in pts) / len(pts)
    flown = sum(math.dist(q, (n0, e0)) for q in pts) / len(pts)
    assert flown == pytest.approx(steady_turn_radius_m(p, 1.0, 0.09), rel=0.02)
    assert g.min_loiter_radius_m(1.5) > g.min_loiter_radius_m(1.0) > 1.0 * p.m11 / p.d22
    assert g.min_loiter_radius_m() == g.min_loiter_radius_m(1.5)


def test_loiter_at_refuses_a_circle_too_tight_for_the_speed():
    g = loitering_reference()
    with pytest.raises(ConfigError, match="radius_m"):
        g.loiter_at(50.0, 0.0, 5.0, radius_m=0.9 * g.min_loiter_radius_m())
    with pytest.raises(ConfigError, match="radius_m"):
        g.loiter_at(50.0, 0.0, 5.0, radius_m=-3.0)
    g.set_speed(0.5)
    g.loiter_at(50.0, 0.0, 5.0, radius_m=0.9 * g.min_loiter_radius_m(1.5))  # slower: it fits
    with pytest.raises(ConfigError, match="speed_mps"):
        g.set_speed(float("nan"))


@pytest.mark.parametrize("clockwise", [True, False])
def test_loiter_angle_counts_turns_in_the_loiter_direction(clockwise):
    g = loitering_reference()
    g.loiter_at(0.0, 60.0, 5.0, radius_m=25.0, clockwise=clockwise)
    assert g.loiter_angle_rad == 0.0 and not g.loiter_settled
    fly_reference(g, 60.0)
    assert g.loiter_settled
    a0 = g.loiter_angle_rad
    r = 25.0
    pts = fly_reference(g, 300.0)
    assert max(abs(math.dist(q, (0.0, 60.0)) - r) for q in pts) < 0.2 * r
    speed = math.hypot(g.vehicle.sd[5], g.vehicle.sd[6])
    assert g.loiter_angle_rad - a0 == pytest.approx(300.0 * speed / r, rel=0.05)  # positive either way
    # seen from above (x north, y east), clockwise means the bearing from the centre increases
    b0 = math.atan2(pts[0][1] - 60.0, pts[0][0])
    b1 = math.atan2(pts[10][1] - 60.0, pts[10][0])
    assert ((b1 - b0 + math.pi) % (2 * math.pi) - math.pi > 0) == clockwise


@pytest.mark.parametrize("heading_deg, centre_east_m", [(0.0, 60.0), (90.0, 150.0), (180.0, 25.0), (90.0, 5.0)])
def test_loiter_item_is_entered_without_swinging_out(heading_deg, centre_east_m):
    """A mission loiter starts wherever the vehicle is: far off, on the circle going the wrong way
    (heading south on the west side of a clockwise circle), or just beside the centre."""
    g = WaypointGuidance(VehicleParams(), (0.0, 0.0, 5.0, 0.0, math.radians(heading_deg), 1.5, 0.0, 0.0, 0.0, 0.0),
                         max_step=0.02)
    g.loiter_at(0.0, centre_east_m, 5.0, radius_m=25.0)
    dists = [math.dist(q, (0.0, centre_east_m)) for q in fly_reference(g, 300.0)]
    first_on = next(i for i, d in enumerate(dists) if abs(d - 25.0) <= 0.2 * 25.0)
    assert max(dists[first_on + 1:]) <= 1.2 * 25.0 + 0.05
    assert abs(dists[-1] - 25.0) < 0.5 and g.loiter_settled


def test_loiter_angle_is_zero_when_not_loitering():
    g = loitering_reference()
    g.set_waypoints([Waypoint(100.0, 0.0, 5.0)])
    fly_reference(g, 10.0)
    assert g.loiter_angle_rad == 0.0 and not g.loiter_settled
    g.set_velocity_target(1.0, 0.0, 0.0)
    assert g.loiter_angle_rad == 0.0


def test_default_loiter_is_flown_slower_when_the_speed_does_not_fit_it():
    g = loitering_reference()
    assert g.min_loiter_radius_m(1.5) > g.settings.loiter_radius_m  # 15 m does not fit 1.5 m/s
    g.hold()
    pts = fly_reference(g, 200.0)
    centre = g._hold_point
    assert max(math.dist(q, centre[:2]) for q in pts[200:]) <= 1.2 * g.settings.loiter_radius_m
    assert g.min_loiter_radius_m(g.law.speed_mps) <= g.settings.loiter_radius_m + 1e-9


def test_hold_circles_the_way_the_reference_is_turning():
    g = loitering_reference()
    g.law.yaw_rate_radps = -0.1
    g.vehicle.advance(20.0)
    g.hold()
    assert not g._loiter.clockwise
    g.law.yaw_rate_radps = 0.0
    g.set_velocity_target(1.5, 0.0, 0.0)
    fly_reference(g, 60.0, track=False)
    g.hold()
    assert g._loiter.clockwise


def test_approach_distance_is_validated():
    with pytest.raises(ConfigError, match="guidance.approach_distance_m"):
        load_config(overrides={"guidance.approach_distance_m": 0.01})
    with pytest.raises(ConfigError, match="approach_m"):
        loitering_reference().set_position_target(10.0, 0.0, 5.0, approach_m=0.0)
