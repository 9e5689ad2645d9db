"""Controller properties: parameters, projection, Lyapunov decrease, finiteness, determinism."""

import math
import random

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core.controller import (
    AdaptiveController,
    ControllerGains,
    ControllerInputError,
    ReferenceSample,
    true_parameter_vectors,
)
from autopilot.core.dynamics import PythonPlant, derivatives, rk4_step
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.core.reference import CommandedReferenceTorques, VirtualVehicle
from autopilot.vehicle_files import load_params_yaml, save_params_yaml

P = VehicleParams()


# --- parameters --------------------------------------------------------------------------------------
def test_table_a1_defaults_and_yaml_round_trip(tmp_path):
    assert (P.m11, P.m22, P.m33, P.m55, P.m66) == (1116, 2133, 2133, 4061, 4061)
    assert (P.d11, P.d22, P.d33, P.d55, P.d66, P.G) == (25.5, 138, 138, 490, 490, 69.42)
    path = tmp_path / "v.yaml"
    save_params_yaml(P.scaled(1.1), path)
    assert load_params_yaml(path) == P.scaled(1.1)


@pytest.mark.parametrize(
    "change, key",
    [({"m11": -1.0}, "m11"), ({"d22": float("nan")}, "d22"), ({"G": "big"}, "G"), ({"m55": 0}, "m55"),
     ({"extra": 1.0}, "extra")],
)
def test_invalid_parameters_are_refused_naming_the_key(change, key):
    data = P.to_dict() | change
    with pytest.raises(ConfigError, match=rf"vehicle\.{key}"):
        VehicleParams.from_dict(data)


def test_missing_parameter_key_named(tmp_path):
    data = P.to_dict()
    del data["d66"]
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump({"plant": data}))
    with pytest.raises(ConfigError, match="plant.d66: missing"):
        load_params_yaml(path, key="plant")


@pytest.mark.parametrize("bad", [{"d1": 1.0}, {"d2": 0.0}, {"rho_u": -5}, {"gamma_a": float("inf")},
                                 {"box_hi": 0.05}, {"c3": 1.0}])
def test_invalid_gains_refused(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        ControllerGains.from_dict(bad)


# --- helpers -----------------------------------------------------------------------------------------
def _random_case(rng):
    s = (rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(0, 50), rng.uniform(-0.7, 0.7),
         rng.uniform(-4, 4), rng.uniform(-1, 9), rng.uniform(-2, 2), rng.uniform(-2, 2),
         rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
    law = CommandedReferenceTorques(speed_mps=rng.uniform(1, 6), pitch_rad=rng.uniform(-0.3, 0.3),
                                    yaw_rate_radps=rng.uniform(-0.1, 0.1))
    sd = (rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(0, 50), rng.uniform(-0.4, 0.4),
          rng.uniform(-4, 4), rng.uniform(1, 8), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4),
          rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
    return s, VirtualVehicle(P, sd, law)


def _lyapunov(ctrl, s, ref, theta_hats):
    """V1 (part 1) or V3 (part 2) at (s, ref) with estimates ``theta_hats`` (spec D.4, D.5)."""
    out, _ = ctrl.evaluate(s, ref)
    e = out.errors
    if ctrl.saturated:
        h = lambda x: math.log(math.cosh(x))  # noqa: E731
    else:
        h = lambda x: 0.5 * x * x  # noqa: E731
    V = 0.5 * P.m11 * e.z1**2 + 0.5 * P.m66 * e.z2**2
    V += P.m11 * h(out.ue_tilde) + P.m55 * h(out.qe_tilde) + P.m66 * h(out.re_tilde)
    for ch, th_hat, truth in zip((ctrl.surge, ctrl.pitch, ctrl.yaw), theta_hats, true_parameter_vectors(P)):
        V += sum(0.5 * (t - th) ** 2 / g for t, th, g in zip(truth, th_hat, ch.gamma))
    return V, out


@pytest.mark.parametrize("kind", ["unsaturated", "saturated"])
def test_lyapunov_function_decreases_along_closed_loop(kind):
    """dV/dt along the continuous closed loop equals the spec's negative-definite formula."""
    rng = random.Random(7 if kind == "saturated" else 8)
    g = ControllerGains()
    checked = 0
    for _ in range(60):
        s, ref_vehicle = _random_case(rng)
        ctrl = AdaptiveController(P, g, kind, estimate_factor=rng.uniform(0.5, 2.0))
        ref = ref_vehicle.sample()
        out, (Yu, Yq, Yr) = ctrl.evaluate(s, ref)
        eu, eq, er = out.ue_tilde, out.qe_tilde, out.re_tilde
        sig = (math.tanh(eu), math.tanh(eq), math.tanh(er)) if ctrl.saturated else (eu, eq, er)
        rates = [[-gi * yi * sg for gi, yi in zip(ch.gamma, Y)]
                 for ch, Y, sg in zip((ctrl.surge, ctrl.pitch, ctrl.yaw), (Yu, Yq, Yr), sig)]
        th0 = [list(ch.theta_hat) for ch in (ctrl.surge, ctrl.pitch, ctrl.yaw)]
        tau = (out.tau_u, out.tau_q, out.tau_r)
        sdot = derivatives(s, *tau, P)
        delta = 1e-6
        vals = []
        for sign in (1.0, -1.0):
            k = sign * delta
            s_k = tuple(a + k * b for a, b in zip(s, sdot))
            sd_k = tuple(a + k * b for a, b in zip(ref.sd, ref.sd_dot))
            ref_k = ReferenceSample(sd_k, ref_vehicle.rate(k, sd_k))
            th_k = [[a + k * b for a, b in zip(t, r)] for t, r in zip(th0, rates)]
            vals.append(_lyapunov(ctrl, s_k, ref_k, th_k)[0])
        vdot = (vals[0] - vals[1]) / (2 * delta)
        e = out.errors
        f = (lambda x: math.tanh(x) ** 2) if ctrl.saturated else (lambda x: x * x)
        formula = (-P.m11 * g.c1 * e.z1**2 - P.m66 * g.c2 * e.z2**2 - (P.m11 * g.rho_u + P.d11) * f(eu)
                   - (P.m55 * g.rho_q + P.d55) * f(eq) - (P.m66 * g.rho_r + P.d66) * f(er))
        assert formula <= 0.0
        assert vdot == pytest.approx(formula, rel=1e-5, abs=1e-3)
        checked += 1
    assert checked == 60


def test_lyapunov_decreases_on_a_simulated_trajectory():
    """V3 is non-increasing step to step on a fine-step closed-loop run while projection is idle."""
    ref_vehicle = VirtualVehicle(P, (0, 0, 20, 0, 0, 2, 0, 0, 0, 0), CommandedReferenceTorques(speed_mps=2.0))
    plant = PythonPlant(P, (-5, 8, 15, 0, 0.3, 1, 0, 0, 0, 0), max_step=0.0005)
    ctrl = AdaptiveController(P, ControllerGains(), "saturated", estimate_factor=0.8)
    dt = 0.0005
    prev = None
    for _ in range(2000):
        ref = ref_vehicle.sample()
        V, _ = _lyapunov(ctrl, plant.state, ref, [ch.theta_hat for ch in (ctrl.surge, ctrl.pitch, ctrl.yaw)])
        out = ctrl.step(plant.state, ref, dt)
        assert not ctrl.projection_active
        if prev is not None:
            assert V <= prev * (1 + 1e-9)
        prev = V
        plant.set_inputs((out.tau_u, out.tau_q, out.tau_r))
        plant.step(dt)
        ref_vehicle.advance(dt)


# --- projection --------------------------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(
    Y=st.lists(st.floats(-1e6, 1e6), min_size=9, max_size=9),
    error=st.floats(-50, 50),
    dt=st.floats(1e-4, 10.0),
    factor=st.floats(0.1, 4.0),
)
def test_projection_keeps_every_estimate_in_its_box(Y, error, dt, factor):
    ctrl = AdaptiveController(P, ControllerGains(gamma_a=1.0), estimate_factor=factor)
    for ch in (ctrl.surge, ctrl.pitch, ctrl.yaw):
        for _ in range(3):
            ch.adapt(Y[: len(ch.theta_hat)], error, dt)
            for th, lo, hi in zip(ch.theta_hat, ch.lo, ch.hi):
                assert lo <= th <= hi
    ratios = ctrl.estimate_ratios()
    assert all(0.1 - 1e-12 <= r <= 4.0 + 1e-12 for r in ratios)


def test_projection_box_signs_follow_the_true_parameters():
    ctrl = AdaptiveController(P)
    # m11 - m22 < 0: its box is [-4, -0.1] x |m11 - m22|.
    i = ctrl.yaw.names.index("m11-m22")
    t = P.m11 - P.m22
    assert ctrl.yaw.lo[i] == pytest.approx(4 * t) and ctrl.yaw.hi[i] == pytest.approx(0.1 * t)
    assert ctrl.yaw.theta_hat[i] == pytest.approx(0.4 * t)


# --- robustness and determinism ---------------------------------------------------------------------
def test_no_nan_over_many_random_states():
    rng = random.Random(11)
    for kind in ("saturated", "unsaturated"):
        ctrl = AdaptiveController(P, kind=kind)
        for _ in range(3000):
            s, ref_vehicle = _random_case(rng)
            s = tuple(v * rng.choice((1, 10, 100)) if i < 3 else v for i, v in enumerate(s))
            out = ctrl.step(s, ref_vehicle.sample(), 0.01)
            assert all(math.isfinite(v) for v in (out.tau_u, out.tau_q, out.tau_r))
        assert all(math.isfinite(v) for v in ctrl.estimate_ratios())


@pytest.mark.parametrize("index", range(10))
def test_non_finite_input_is_an_error_and_estimates_are_untouched(index):
    rng = random.Random(index)
    s, ref_vehicle = _random_case(rng)
    ctrl = AdaptiveController(P)
    before = ctrl.estimates()
    bad = list(s)
    bad[index] = float("nan") if index % 2 else float("inf")
    with pytest.raises(ControllerInputError, match="not finite"):
        ctrl.step(bad, ref_vehicle.sample(), 0.01)
    ref = ref_vehicle.sample()
    bad_ref = ReferenceSample(ref.sd[:index] + (float("nan"),) + ref.sd[index + 1:], ref.sd_dot)
    with pytest.raises(ControllerInputError, match="reference"):
        ctrl.step(s, bad_ref, 0.01)
    assert ctrl.estimates() == before


def test_pitch_singularity_guard():
    _, ref_vehicle = _random_case(random.Random(3))
    ctrl = AdaptiveController(P)
    s = (0, 0, 10, math.pi / 2 - 1e-3, 0, 1, 0, 0, 0, 0)
    with pytest.raises(ControllerInputError, match="singularity"):
        ctrl.step(s, ref_vehicle.sample(), 0.01)


def test_central_and_fast_derivative_modes_agree_in_closed_loop():
    from autopilot.sim.harness import run_scenario

    a = run_scenario("paper", duration=20, record_estimates=False)
    b = run_scenario("paper", duration=20, record_estimates=False, derivative_mode="central")
    gap = max(abs(x - y) for sa, sb in zip(a.states, b.states) for x, y in zip(sa, sb))
    assert 0 < gap < 1e-6


def test_bit_identical_rerun():
    from autopilot.sim.harness import run_scenario

    a = run_scenario("paper", duration=15)
    b = run_scenario("paper", duration=15)
    assert a.states == b.states and a.taus == b.taus and a.ratios == b.ratios


def test_rk4_is_fourth_order():
    f = lambda t, s: derivatives(s, 500.0, 100.0, -200.0, P)  # noqa: E731
    s0 = (0, 0, 10, 0.1, 0.2, 2.0, 0.1, -0.1, 0.05, 0.02)

    def integrate(h, T=4.0):
        s = s0
        for i in range(int(round(T / h))):
            s = rk4_step(f, i * h, s, h)
        return s

    exact = integrate(0.001)
    e1 = max(abs(a - b) for a, b in zip(integrate(0.2), exact))
    e2 = max(abs(a - b) for a, b in zip(integrate(0.1), exact))
    assert 12 < e1 / e2 < 20  # 2^4 = 16


def test_current_moves_a_vehicle_at_rest_with_the_water():
    plant = PythonPlant(P, (0, 0, 10, 0, 0, 0, 0, 0, 0, 0))
    plant.set_inputs((0, 0, 0), current_ned=(0.5, -0.2, 0.0))
    for _ in range(100):
        plant.step(0.1)
    x, y, z = plant.state[:3]
    assert (x, y, z) == pytest.approx((5.0, -2.0, 10.0), abs=1e-9)
