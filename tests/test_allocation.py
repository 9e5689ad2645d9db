"""Control allocation: exact inside the limits, documented degradation outside, inverse, config."""

from __future__ import annotations

import gc
import math
import pickle
import weakref

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from autopilot.core.allocation import ActuatorLayout, achieved_tau, achieved_wrench, allocate, default_layout
from autopilot.core.params import ConfigError
from autopilot.vehicle_files import load_layout_yaml

L = default_layout()
CAP = (12000.0, 9200.0, 16000.0)  # surge [N], pitch [N m], yaw [N m] of the default layout


def test_default_layout_is_the_papers_vehicle_and_fits_the_saturated_controller_peaks():
    xs = [t.position[0] for t in L.thrusters]
    assert max(abs(x) for x in xs) <= 5.56 / 2
    assert L.capacity() == pytest.approx(CAP)
    peaks = (10e3, 6e3, 13e3)
    assert all(c > p for c, p in zip(L.capacity(), peaks))
    r = allocate(L, peaks)
    assert not r.saturated and r.at_limit == ()


@settings(max_examples=300, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_inside_the_limits_the_demand_is_reproduced_with_no_sway_heave_or_roll(a, b, c):
    tau = (a * CAP[0], b * CAP[1], c * CAP[2])
    r = allocate(L, tau)
    assert r.achieved == pytest.approx(tau, rel=1e-9, abs=1e-6)
    assert not r.saturated
    X, Y, Z, K, M, N = r.achieved_wrench
    assert abs(Y) < 1e-6 and abs(Z) < 1e-6 and abs(K) < 1e-6
    for t, f in zip(L.thrusters, r.thrust):
        assert t.min_thrust - 1e-9 <= f <= t.max_thrust + 1e-9
    # the inverse (what the SIL bridge applies) gives back the same forces
    assert achieved_wrench(L, r.thrust) == pytest.approx(r.achieved_wrench, abs=1e-9)
    assert achieved_tau(L, r.thrust) == pytest.approx(r.achieved, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_outside_the_limits_each_axis_saturates_at_its_capacity_independently(a, b, c):
    tau = (a * CAP[0], b * CAP[1], c * CAP[2])
    r = allocate(L, tau)
    expected = tuple(max(-cap, min(cap, t)) for t, cap in zip(tau, CAP))
    assert r.achieved == pytest.approx(expected, rel=1e-9, abs=1e-6)
    assert r.loss == pytest.approx(tuple(t - e for t, e in zip(tau, expected)), rel=1e-9, abs=1e-6)
    assert r.saturated == any(abs(t) > cap * (1 + 1e-6) for t, cap in zip(tau, CAP))
    X, Y, Z, K, M, N = r.achieved_wrench
    assert abs(Y) < 1e-6 and abs(Z) < 1e-6 and abs(K) < 1e-6
    for t, f in zip(L.thrusters, r.thrust):
        assert t.min_thrust <= f <= t.max_thrust


def test_saturation_reports_the_actuators_at_their_limits():
    r = allocate(L, (20000.0, 0.0, 0.0))
    assert r.saturated and r.at_limit == ("main",) and r.loss == pytest.approx((8000.0, 0.0, 0.0), abs=1e-6)
    assert r.thrust[1:] == (0.0, 0.0, 0.0, 0.0)
    r = allocate(L, (0.0, -1e5, 0.0))
    assert set(r.at_limit) == {"bow_vertical", "stern_vertical"} and r.achieved[1] == pytest.approx(-9200.0)


def test_allocation_is_deterministic_and_rejects_non_finite_demands():
    a, b = allocate(L, (1234.5, -678.9, 4321.0)), allocate(L, (1234.5, -678.9, 4321.0))
    assert a == b
    for bad in ((math.nan, 0, 0), (0, math.inf, 0), (1.0, 2.0)):
        with pytest.raises(ValueError):
            allocate(L, bad)


def test_redundant_layout_shares_the_load_and_weights_set_the_priority():
    # two identical main thrusters side by side: surge is split evenly, no yaw from the offset
    lay = ActuatorLayout.from_dict({"thrusters": [
        {"name": "port", "position": [-2.7, -0.3, 0], "direction": [1, 0, 0], "min_thrust": -6000, "max_thrust": 6000},
        {"name": "stbd", "position": [-2.7, 0.3, 0], "direction": [1, 0, 0], "min_thrust": -6000, "max_thrust": 6000},
        {"name": "bow_v", "position": [2.3, 0, 0], "direction": [0, 0, 1], "min_thrust": -2000, "max_thrust": 2000},
        {"name": "stern_v", "position": [-2.3, 0, 0], "direction": [0, 0, 1], "min_thrust": -2000, "max_thrust": 2000},
    ]})
    r = allocate(lay, (8000.0, 1000.0, 500.0))
    assert r.achieved == pytest.approx((8000.0, 1000.0, 500.0), rel=1e-9)
    assert r.thrust[0] + r.thrust[1] == pytest.approx(8000.0)
    # surge at the limit and a yaw demand: the differential thrust is what is left
    r = allocate(lay, (12000.0, 0.0, 600.0))
    assert r.achieved[0] + r.achieved[2] < 12000.0 + 600.0 and r.saturated


def test_fins_act_only_with_speed_and_the_inverse_accounts_for_it():
    fin = {"name": "rudder", "position": [-2.6, 0, 0], "lift_direction": [0, 1, 0], "lift_coefficient": 400.0,
           "max_angle": 0.5}
    data = default_layout().to_dict()
    data["fins"] = [fin]
    lay = ActuatorLayout.from_dict(data)
    r0 = allocate(lay, (0.0, 0.0, 1000.0), u=0.0)
    assert r0.fin_angle == (0.0,) or abs(r0.fin_angle[0]) < 1e-9
    r = allocate(lay, (0.0, 0.0, 1000.0), u=2.0)
    assert r.achieved == pytest.approx((0.0, 0.0, 1000.0), abs=1e-6)
    w = achieved_wrench(lay, r.thrust, r.fin_angle, u=2.0)
    assert w == pytest.approx(r.achieved_wrench, abs=1e-6)
    assert achieved_wrench(lay, [0] * 5, [0.2], u=2.0)[5] == pytest.approx(-400.0 * 4 * 0.2 * 2.6)  # aft fin: N = x Fy


def test_inverse_clips_to_the_actuator_limits_and_refuses_commands_for_missing_actuators():
    w = achieved_wrench(L, [50000.0, 0, 0, 0, 0])
    assert w[0] == 12000.0
    assert achieved_wrench(L, [50000.0, 0, 0, 0, 0], clip=False)[0] == 50000.0
    assert achieved_wrench(L, [100.0, 0, 0, 0, 0, 0.0]) == achieved_wrench(L, [100.0])  # unused bus slot 5
    with pytest.raises(ValueError):
        achieved_wrench(L, [0, 0, 0, 0, 0, 5.0])
    with pytest.raises(ValueError):
        achieved_wrench(L, [math.nan])


def test_a_layout_carries_its_fast_path_and_is_freed_when_dropped():
    layout = default_layout(6.0)
    tau = (100.0, 50.0, -20.0)
    first = allocate(layout, tau)
    copy = pickle.loads(pickle.dumps(layout))   # as a Dask worker gets it
    assert copy == layout and allocate(copy, tau) == first
    assert achieved_tau(copy, first.thrust) == achieved_tau(layout, first.thrust)
    alive = weakref.ref(layout)
    del layout
    gc.collect()
    assert alive() is None, "something outside the layout (a module-level cache) still holds it"


def test_yaml_roundtrip(tmp_path):
    p = tmp_path / "vehicle.yaml"
    p.write_text(yaml.safe_dump({"actuators": L.to_dict()}))
    assert load_layout_yaml(p) == L


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d["thrusters"][1].pop("max_thrust"), "actuators.thrusters[1].max_thrust"),
    (lambda d: d["thrusters"][0].update(min_thrust=10, max_thrust=5), "actuators.thrusters[0].max_thrust"),
    (lambda d: d["thrusters"][2].update(direction=[0, 0, 0]), "actuators.thrusters[2].direction"),
    (lambda d: d["thrusters"][3].update(position=[1, 2]), "actuators.thrusters[3].position"),
    (lambda d: d["thrusters"][3].update(position=[1, "a", 0]), "actuators.thrusters[3].position[1]"),
    (lambda d: d["thrusters"][4].update(colour="red"), "actuators.thrusters[4].colour"),
    (lambda d: d["thrusters"][4].update(min_thrust=math.nan), "actuators.thrusters[4].min_thrust"),
    (lambda d: d.update(weights={"surge": -1}), "actuators.weights.surge"),
    (lambda d: d.update(weights={"heading": 1}), "actuators.weights.heading"),
    (lambda d: d.update(extra=1), "actuators.extra"),
    (lambda d: d.update(fins=[{"name": "f"}]), "actuators.fins[0].position"),
    (lambda d: d["thrusters"][1].update(name="main"), "duplicate actuator name 'main'"),
    (lambda d: [d["thrusters"].pop(3), d["thrusters"].pop(3)], "no yaw moment"),
])
def test_layout_validation_errors_name_the_key(mutate, key):
    d = L.to_dict()
    mutate(d)
    with pytest.raises(ConfigError) as exc:
        ActuatorLayout.from_dict(d)
    assert key in str(exc.value)


def test_yaml_errors_name_the_file_and_key(tmp_path):
    d = L.to_dict()
    d["thrusters"][0]["max_thrust"] = "lots"
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump({"actuators": d}))
    with pytest.raises(ConfigError, match=r"v.yaml:actuators.thrusters\[0\].max_thrust"):
        load_layout_yaml(p)


def _random_layout(draw):
    n = draw(st.integers(3, 7))
    thr = []
    for i in range(n):
        pos = [draw(st.floats(-2.7, 2.7)), draw(st.floats(-0.4, 0.4)), draw(st.floats(-0.4, 0.4))]
        d = [draw(st.floats(-1, 1)) for _ in range(3)]
        if sum(c * c for c in d) < 0.01:
            d = [1.0, 0.0, 0.0]
        hi = draw(st.floats(100, 5000))
        lo = -draw(st.floats(0, 5000))
        thr.append({"name": f"t{i}", "position": pos, "direction": d, "min_thrust": lo, "max_thrust": hi})
    return thr


@st.composite
def layouts(draw):
    thr = _random_layout(draw)
    # always able to produce surge, pitch and yaw
    thr += [{"name": "m", "position": [-2.7, 0, 0], "direction": [1, 0, 0], "min_thrust": -3000, "max_thrust": 3000},
            {"name": "v", "position": [2.0, 0, 0], "direction": [0, 0, 1], "min_thrust": -800, "max_thrust": 800},
            {"name": "h", "position": [2.0, 0, 0], "direction": [0, 1, 0], "min_thrust": -800, "max_thrust": 800}]
    return ActuatorLayout.from_dict({"thrusters": thr})


@settings(max_examples=150, deadline=None)
@given(layouts(), st.floats(-2e4, 2e4), st.floats(-2e4, 2e4), st.floats(-2e4, 2e4))
def test_any_layout_gets_the_weighted_least_squares_optimum_within_its_limits(lay, tu, tq, tr):
    """KKT conditions of the documented problem hold: no feasible direction lowers the error."""
    r = allocate(lay, (tu, tq, tr))
    lo, hi = lay.lower(), lay.upper()
    f = np.array(r.thrust)
    assert np.all(f >= lo) and np.all(f <= hi)
    B = lay.effectiveness(0.0)
    W = np.asarray(lay.weights)
    target = np.array([tu, 0, 0, 0, tq, tr])
    grad = (W[:, None] * B).T @ (W * (B @ f - target))  # d/df of 0.5 ||W (B f - t)||^2
    scale = np.maximum(np.abs(lo), np.abs(hi))
    g = grad * scale  # in the solver's normalised variables
    tol = 1e-6 * (1.0 + float(np.max(np.abs((W[:, None] * B * scale).T @ (W * target)))))
    span = hi - lo
    at_lo = f <= lo + 1e-9 * span
    at_hi = f >= hi - 1e-9 * span
    free = ~(at_lo | at_hi)
    assert np.all(np.abs(g[free]) <= tol), g
    assert np.all(g[at_lo & ~at_hi] >= -tol) and np.all(g[at_hi & ~at_lo] <= tol)
    # and the achieved forces are what the inverse says
    assert achieved_wrench(lay, r.thrust) == pytest.approx(r.achieved_wrench, abs=1e-6)
