"""FMU (CS and ME, FMI 2 and 3) against the Python reference dynamics, and the ocean current physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import VehicleParams
from plant_fmu import build
from plant_fmu.plant import FmuPlant
from plant_fmu.testing import MeRk4Plant, excitation

S0 = (1.0, -2.0, 3.0, 0.1, 0.5, 1.5, 0.1, -0.05, 0.01, 0.02)
TOL = 1e-9


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    cache = tmp_path_factory.getbasetemp() / "fmu-cache"
    return {v: build.cached_fmu(v, cache=cache) for v in (2, 3)}


def run_pair(ref, dut, t_end: float, dt: float, excite=excitation):
    """Drive both plants with the same inputs (computed from the reference state); max |diff| per state."""
    n = int(round(t_end / dt))
    worst = np.zeros(10)
    for _ in range(n):
        tau, cur = excite(ref.time, ref.state)
        ref.set_inputs(tau, cur)
        dut.set_inputs(tau, cur)
        a, b = ref.step(dt), dut.step(dt)
        worst = np.maximum(worst, np.abs(np.subtract(a, b)))
    return worst, ref.state


@pytest.mark.parametrize("version", [2, 3])
def test_cosimulation_matches_python_over_100s(fmus, version):
    p = VehicleParams()
    ref = PythonPlant(p, S0)
    with FmuPlant(p, S0, fmi_version=version, fmu_path=fmus[version]) as dut:
        worst, final = run_pair(ref, dut, 100.0, 0.01)
        assert dut.time == pytest.approx(100.0)
    assert worst.max() <= TOL, worst
    # the run is not trivial: the vehicle moved and turned
    assert math.hypot(final[0] - S0[0], final[1] - S0[1]) > 10.0 and abs(final[4] - S0[4]) > 1.0


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_rk4_matches_python_over_100s(fmus, version):
    """ME: the same RK4 (autopilot.core.dynamics.rk4_step) over the FMU's ME derivatives."""
    p = VehicleParams()
    ref = PythonPlant(p, S0)
    dut = MeRk4Plant(fmus[version], version, p, S0)
    try:
        worst, _ = run_pair(ref, dut, 100.0, 0.01)
        assert dut.outputs() == dut.state  # outputs are the ME states
    finally:
        dut.close()
    assert worst.max() <= TOL, worst


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_with_fmpys_own_solver(fmus, version):
    """fmpy.simulate_fmu integrates the ME interface with its CVode solver; compare to a fine RK4 reference."""
    from fmpy import simulate_fmu

    start = dict(zip(("x0", "y0", "z0", "theta0", "psi0", "u0", "v0", "w0", "q0", "r0"), S0))
    t_end = 20.0
    inputs = np.array([(0.0, 400.0, 20.0, 30.0, 0.1, -0.2, 0.05), (t_end, 400.0, 20.0, 30.0, 0.1, -0.2, 0.05)],
                      dtype=[("time", float), ("tau_u", float), ("tau_q", float), ("tau_r", float),
                             ("current_n", float), ("current_e", float), ("current_d", float)])
    res = simulate_fmu(str(fmus[version]), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                       stop_time=t_end, output_interval=0.1, start_values=start, input=inputs,
                       output=["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"])
    ref = PythonPlant(VehicleParams(), S0, max_step=0.001)
    ref.set_inputs((400.0, 20.0, 30.0), (0.1, -0.2, 0.05))
    for _ in range(200):
        ref.step(0.1)
    last = res[-1]
    assert last["time"] == pytest.approx(t_end)
    got = [last[n] for n in ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")]
    np.testing.assert_allclose(got, ref.state, atol=2e-5, rtol=0)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("dt", [0.007, 0.3])
def test_communication_step_not_a_multiple_of_h(fmus, version, dt):
    """dt = 0.007 with h = 0.0025 -> 3 sub-steps of 0.00233 s (0.3 -> 120), exactly as PythonPlant."""
    p = VehicleParams()
    fine = PythonPlant(p, S0, max_step=0.0025)
    coarse = PythonPlant(p, S0, max_step=dt)  # one RK4 step per communication step: a naive FMU
    with FmuPlant(p, S0, max_step=0.0025, fmi_version=version, fmu_path=fmus[version]) as dut:
        worst, _ = run_pair(fine, dut, 7.0, dt)
        for _ in range(int(round(7.0 / dt))):
            coarse.set_inputs(*excitation(coarse.time, coarse.state))
            coarse.step(dt)
        assert worst.max() <= TOL
        # the sub-stepping is real: the naive single step is measurably different from the FMU
        naive = np.max(np.abs(np.subtract(coarse.state, dut.state)))
        assert naive > 100.0 * max(worst.max(), 1e-15), (naive, worst.max())
        # variable communication steps, including exact multiples (0.01 = 4 x 0.0025) and tiny ones
        for step in (0.01, 0.0001, 0.0123, 0.0025, 0.05):
            tau, cur = excitation(fine.time, fine.state)
            fine.set_inputs(tau, cur)
            dut.set_inputs(tau, cur)
            assert np.max(np.abs(np.subtract(fine.step(step), dut.step(step)))) <= TOL


def test_other_params_and_h_are_used(fmus):
    p = VehicleParams(m11=900.0, m22=2500.0, d11=40.0, G=120.0, d66=300.0)
    ref = PythonPlant(p, S0, max_step=0.004)
    with FmuPlant(p, S0, max_step=0.004, fmi_version=2, fmu_path=fmus[2]) as dut:
        worst, _ = run_pair(ref, dut, 20.0, 0.01)
    assert worst.max() <= TOL


@pytest.mark.parametrize("version", [2, 3])
def test_vehicle_at_rest_drifts_with_the_current(fmus, version):
    c = (0.3, -0.2, 0.05)
    with FmuPlant(VehicleParams(), (5.0, 6.0, 7.0, 0.2, 1.0, 0, 0, 0, 0, 0), fmi_version=version,
                  fmu_path=fmus[version]) as dut:
        # theta0 = 0.2 rad is not an equilibrium: give the restoring moment a balancing torque
        tau_q = VehicleParams().G * math.sin(0.2)
        dut.set_inputs((0.0, tau_q, 0.0), c)
        for _ in range(1000):
            s = dut.step(0.01)
    assert dut.time == pytest.approx(10.0)
    np.testing.assert_allclose(s[:3], (5.0 + 10.0 * c[0], 6.0 + 10.0 * c[1], 7.0 + 10.0 * c[2]), atol=1e-12)
    np.testing.assert_allclose(s[3:], (0.2, 1.0, 0, 0, 0, 0, 0), atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_current_shifts_a_moving_vehicle_by_current_times_time(fmus, version):
    """u, v, w are through the water, so the current only adds c * t to the position."""
    c = (0.25, 0.4, -0.1)
    p = VehicleParams()
    with FmuPlant(p, S0, fmi_version=version, fmu_path=fmus[version]) as still, \
            FmuPlant(p, S0, fmi_version=version, fmu_path=fmus[version]) as moving:
        for _ in range(2000):
            tau, _ = excitation(still.time, still.state)
            still.set_inputs(tau, (0, 0, 0))
            moving.set_inputs(tau, c)
            a, b = still.step(0.01), moving.step(0.01)
    np.testing.assert_allclose(np.subtract(b[:3], a[:3]), np.multiply(c, 20.0), atol=1e-9)
    np.testing.assert_allclose(b[3:], a[3:], atol=1e-12)
    assert abs(b[0] - a[0]) > 1.0


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_simulate_fmu_cosimulation_matches_python(fmus, version):
    """The FMU in fmpy's stock CS loop (output_interval = communication step) with 0.007 s steps."""
    from fmpy import simulate_fmu

    start = dict(zip(("x0", "y0", "z0", "theta0", "psi0", "u0", "v0", "w0", "q0", "r0"), S0))
    u = (250.0, -15.0, 40.0, 0.1, 0.3, -0.02)
    inputs = np.array([(0.0, *u), (30.0, *u)],
                      dtype=[("time", float), ("tau_u", float), ("tau_q", float), ("tau_r", float),
                             ("current_n", float), ("current_e", float), ("current_d", float)])
    res = simulate_fmu(str(fmus[version]), fmi_type="CoSimulation", stop_time=7.0, output_interval=0.007,
                       start_values=start, input=inputs, output=["x", "y", "z", "theta", "psi", "u", "v", "w",
                                                                 "q", "r"])
    ref = PythonPlant(VehicleParams(), S0)
    ref.set_inputs(u[:3], u[3:])
    expected = [ref.state] + [ref.step(0.007) for _ in range(len(res) - 1)]
    got = np.array([[row[n] for n in ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")] for row in res])
    assert res[-1]["time"] == pytest.approx(7.0)
    np.testing.assert_allclose(got, np.array(expected), atol=TOL, rtol=0)
