"""The closed-form saturated allocation of a decoupled layout equals the active-set optimum.

``allocate`` solves a decoupled fin-less layout (each commanded axis served by its own actuators,
e.g. the default layout) in plain floats even when the demand exceeds the limits; these tests
compare it with the general active-set solver the other layouts still use."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.core.allocation import (
    ActuatorLayout, Thruster, _active_set_allocate, allocate, default_layout,
)


def _assert_same(layout: ActuatorLayout, tau) -> None:
    got = allocate(layout, tau)
    ref = _active_set_allocate(layout, [float(v) for v in tau], 0.0)
    # 1e-9 relative to the layout's scale: the active-set solver leaves that much dust on idle axes
    thrust = np.maximum(np.abs(layout.lower()), np.abs(layout.upper())).max()
    force = max(np.abs(layout.effectiveness()).sum(axis=1).max() * thrust, 1.0)
    assert np.allclose(got.thrust, ref.thrust, rtol=0, atol=1e-9 * thrust), (tau, got.thrust, ref.thrust)
    assert np.allclose(got.achieved, ref.achieved, rtol=0, atol=1e-9 * force), tau
    assert np.allclose(got.achieved_wrench, ref.achieved_wrench, rtol=0, atol=1e-9 * force), tau
    assert got.saturated == ref.saturated, tau
    assert got.at_limit == ref.at_limit, tau


def test_the_default_layout_is_recognised_as_decoupled_and_a_coupled_one_is_not():
    assert default_layout()._linear.axis == [0, 1, 1, 2, 2]
    # a thruster pushing surge and yaw at once couples two axes: the active-set solver stays
    coupled = ActuatorLayout(thrusters=default_layout().thrusters + (
        Thruster("skewed", (-2.0, 0.5, 0.0), (0.8, 0.6, 0.0), -1000.0, 1000.0),))
    assert coupled._linear.axis is None
    # unequal limits in the lateral pair: the optimum trades sway for yaw, no closed form
    thr = list(default_layout().thrusters)
    thr[3] = Thruster("bow_lateral", thr[3].position, thr[3].direction, -3000.0, 3000.0)
    assert ActuatorLayout(thrusters=tuple(thr))._linear.axis is None


@pytest.mark.parametrize("length", [5.56, 3.0])
def test_random_demands_inside_and_beyond_capacity_match_the_active_set_solver(length):
    layout = default_layout(length)
    cap = np.array(layout.capacity())
    rng = np.random.default_rng(7)
    for _ in range(400):
        # each axis independently well inside, near, or far beyond its capacity, either sign
        factors = rng.choice([0.3, 0.999, 1.0, 1.001, 3.0, 1e3], size=3) * rng.uniform(0.5, 1.0, 3)
        _assert_same(layout, rng.choice([-1.0, 1.0], size=3) * factors * cap)
    for tau in [(1e7, 0.0, 0.0), (0.0, -1e7, 0.0), (0.0, 0.0, 1e7), (cap[0], cap[1], -cap[2])]:
        _assert_same(layout, tau)
    # (far beyond, e.g. 1e12, the active-set solver's own rounding leaves 1e-4 N on idle thrusters)


def test_beyond_capacity_each_axis_is_clipped_and_the_others_are_exact():
    layout = default_layout()
    cap = layout.capacity()
    res = allocate(layout, (2.0 * cap[0], 0.5 * cap[1], -4.0 * cap[2]))
    assert res.saturated
    assert res.achieved == pytest.approx((cap[0], 0.5 * cap[1], -cap[2]), rel=1e-9)
    assert res.achieved_wrench[1:4] == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert set(res.at_limit) == {"main", "bow_lateral", "stern_lateral"}


def test_a_one_sided_thruster_group_saturates_at_zero_on_its_dead_side():
    thr = list(default_layout().thrusters)
    thr[0] = Thruster("main", thr[0].position, thr[0].direction, 0.0, 12000.0)  # no reverse thrust
    layout = ActuatorLayout(thrusters=tuple(thr))
    assert layout._linear.axis is not None
    for tau in [(-500.0, 100.0, 0.0), (-1e5, -2e4, 3e4), (2e4, 0.0, 0.0)]:
        _assert_same(layout, tau)
    assert allocate(layout, (-500.0, 0.0, 0.0)).thrust[0] == 0.0
