"""What the actuators produce of a demand (sim/loop_shared.through_actuators): the compiled closed
form of a fin-less layout gives, bit for bit, the forces of the allocation's own commands."""

import math

import pytest

from autopilot.core.allocation import achieved_tau, allocate, default_layout
from autopilot.sim.loop_shared import through_actuators

LAYOUT = default_layout()
CAP = LAYOUT.capacity()


def _demands():
    """Inside the capacity, at it and beyond it on each axis and on several at once."""
    for fu in (0.0, 0.3, -0.7, 1.0, 2.5):
        for fq in (0.0, 0.5, -1.2, 3.0):
            for fr in (0.0, -0.4, 0.9, 1.5):
                yield (fu * CAP[0], fq * CAP[1], fr * CAP[2])


@pytest.mark.parametrize("tau", list(_demands()))
def test_the_closed_form_is_the_allocations_commands_at_work(tau):
    res = allocate(LAYOUT, tau, 1.5)
    produced, saturated = through_actuators(LAYOUT, tau, 1.5, 1.7)
    assert produced == achieved_tau(LAYOUT, res.thrust, res.fin_angle, u=1.7)
    assert saturated == res.saturated
    assert through_actuators(LAYOUT, tau, 1.5, 1.7, res) == (produced, saturated)


def test_a_non_finite_demand_is_refused_as_before():
    with pytest.raises(ValueError, match="finite"):
        through_actuators(LAYOUT, (math.nan, 0.0, 0.0), 1.0, 1.0)
