"""The reference generator reuses a tick's rate (core/reference.py VirtualVehicle) only while it is
the rate at its state, time and torque-law settings: the trajectory is the one computed afresh."""

from autopilot.core.params import VehicleParams
from autopilot.core.reference import CommandedReferenceTorques, VirtualVehicle

SD0 = (0.0, 0.0, 10.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0)


def _fly(reuse: bool, commands):
    """Step a reference through ``commands`` (speed, yaw rate, depth schedule), changed between the
    sample and the step as guidance does. ``reuse`` False: the state is handed back as a new tuple
    before each step, so no held rate can be reused (every first RK4 stage computed afresh)."""
    torques = CommandedReferenceTorques()
    ref = VirtualVehicle(VehicleParams(), SD0, torques, 0.01)
    for speed, yaw_rate, schedule in commands:
        ref.sample()
        torques.speed_mps, torques.yaw_rate_radps, torques.depth_schedule = speed, yaw_rate, schedule
        if not reuse:
            ref.sd = tuple(list(ref.sd))
        ref.step(0.01)
    return ref.sd, ref.time


def test_a_changed_command_is_not_flown_on_the_last_ticks_rate():
    commands = [(2.0, 0.0, None)] * 3 + [(3.0, 0.05, None)] * 3 + [(3.0, 0.05, ((0.0, 20.0),))] * 3
    held, time_held = _fly(True, commands)
    fresh, time_fresh = _fly(False, commands)
    assert time_held == time_fresh
    assert held == fresh  # bit for bit: a reused rate is the same compiled call on the same inputs


def test_the_sample_is_the_rate_at_the_state_it_holds():
    ref = VirtualVehicle(VehicleParams(), SD0, CommandedReferenceTorques(speed_mps=3.0), 0.01)
    for _ in range(5):
        s = ref.step(0.01)
        assert s.sd == ref.sd and s.sd_dot == ref.rate(ref.time, ref.sd)
    ref.sd = SD0  # replaced from outside: the next sample is of the new state
    assert ref.sample().sd_dot == ref.rate(ref.time, SD0)


def test_a_command_changed_after_the_sample_changes_the_next_sample():
    torques = CommandedReferenceTorques(speed_mps=2.0)
    ref = VirtualVehicle(VehicleParams(), SD0, torques, 0.01)
    ref.step(0.01)  # holds the sample at the new state, under speed 2 m/s
    torques.speed_mps, torques.depth_schedule = 3.0, ((0.0, 20.0),)
    new = CommandedReferenceTorques(speed_mps=3.0, depth_schedule=((0.0, 20.0),))
    other = VirtualVehicle(VehicleParams(), SD0, new, 0.01)
    other.sd, other.time = ref.sd, ref.time
    old_rate = VirtualVehicle(VehicleParams(), SD0, CommandedReferenceTorques(speed_mps=2.0), 0.01).rate(ref.time, ref.sd)
    assert ref.sample().sd_dot == other.sample().sd_dot != old_rate
