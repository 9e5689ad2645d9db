"""What ``run_scenario`` (:mod:`autopilot.sim.harness`) does with a vehicle file, and with a plant that
has fins of its own: the run's arguments the file gives, the fin commands handed to the plant, the
fins' summary. Apart from the harness to keep it short; imports neither the harness nor the batch."""

from __future__ import annotations

from typing import Any

from autopilot.core.allocation import achieved_tau, allocate
from autopilot.core.dynamics import fin_moments


def load(vehicle):
    """A :class:`~autopilot.vehicle_files.Vehicle` from itself, a name or a file."""
    from autopilot.vehicle_files import Vehicle, load_vehicle

    return vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)


def vehicle_arguments(vehicle, actuator_limits: bool) -> dict[str, Any]:
    """``run_scenario``'s arguments a vehicle file gives (its scenario: :func:`on_vehicle`): the
    layout, the gains, the plant's thruster dynamics and actuators, actuator awareness (None: the
    harness's default, on with the actuator limits)."""
    from plant_fmu.plant import ThrusterDynamics

    td = ThrusterDynamics(vehicle.thruster_time_constant_s, vehicle.thruster_rate_limit)
    aware = None if vehicle.actuator_aware is None else vehicle.actuator_aware and actuator_limits
    return {"layout": vehicle.actuators, "gains": vehicle.gains, "thrusters": None if td.is_off else td,
            "actuator_aware": aware, "plant_actuators": vehicle.plant_actuators if vehicle.has_plant_actuators else None}


def fly_finned_plant(plant, layout, tau, nav, state, current, allocation=None):
    """Give a plant with its own fins its inputs for the step: with ``layout`` (actuator limits on),
    the allocation's thrusts as forces and its fin angles as the fins' commands; without, ``tau``
    as ideal forces. Returns ``((tau_u, tau_q, tau_r) acting at the step's start, saturated)``:
    the thrusts' forces plus the plant's fins' moments at their deflections then."""
    saturated = False
    if layout is None:
        plant.set_inputs(tau, current)
    else:
        res = allocation if allocation is not None else allocate(layout, tau, nav[5])
        plant.set_inputs(achieved_tau(layout, res.thrust, (), u=0.0), current, res.fin_angle)
        saturated = res.saturated
    mq, nr = fin_moments(state, plant.actuators, plant.fin_angles)
    return (plant.tau[0], plant.tau[1] + mq, plant.tau[2] + nr), saturated


def fin_summary(angles: list[tuple[float, ...]], dt: float) -> dict[str, float]:
    """The largest fin deflection [rad] and deflection rate [rad/s] of the run (the plant's servos)."""
    rates = [abs(b - a) / dt for p, n in zip(angles, angles[1:]) for a, b in zip(p, n)]
    return {"peak_fin_angle_rad": max(abs(a) for row in angles for a in row),
            "peak_fin_rate_radps": max(rates, default=0.0)}
