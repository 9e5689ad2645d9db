"""The PID baseline (docs/pid.md): its closed-loop poles, its tracking on the paper vehicle, its
anti-windup, the batch against the scalar loop, and the configuration that selects it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from autopilot.campaign.fly import METRICS, fly_chunk, fly_run
from autopilot.campaign.spec import spec_from_dict
from autopilot.core.allocation import ActuatorLayout, Thruster, default_layout
from autopilot.core.controller import ControllerInputError, ReferenceSample
from autopilot.core.law import pid as law
from autopilot.core.law.plant import plant_rate
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.core.pid import PidController
from autopilot.core.pid_gains import PidSettings, chain_poles
from autopilot.daemon.config import load_config
from autopilot.sim import batch
from autopilot.sim.harness import run_scenario
from autopilot.sim.scenarios import get_scenario

PAPER = VehicleParams()
#: Prestero's REMUS 100 on the diagonal model (docs/pid.md quotes the set)
REMUS = VehicleParams(m11=31.41, m22=65.98, m33=65.98, m55=8.33, m66=8.33, d11=2.43, d22=42.9, d33=42.9,
                      d55=3.0, d66=3.0, G=5.86)
#: the chains' states, as offsets from the trim: index into (state 0..9, integrals 10..12)
CHAINS = {
    "surge": ((10, 0, 5), 0),           # xi_a, x, u -> tau_u
    "pitch": ((11, 2, 3, 8), 1),        # xi_v, z, theta, q -> tau_q
    "yaw": ((12, 1, 4, 9), 2),          # xi_c, y, psi, r -> tau_r
}


def trim(speed):
    """Straight and level flight north at ``speed`` on the reference itself."""
    s = np.array([0.0, 0.0, 20.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0, 0.0])
    sdd = np.array([speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    return s, s.copy(), sdd


def torque_jacobian(ctrl, speed, h=1e-6):
    """d tau / d (state, integrals) of the compiled law at the trim, by central differences."""
    s0, sd, sdd = trim(speed)
    jac = np.zeros((3, 13))
    for j in range(13):
        taus = []
        for sign in (1.0, -1.0):
            s, mem, out = s0.copy(), np.zeros(law.N_PID_MEM), np.zeros(4)
            if j < 10:
                s[j] += sign * h
            else:
                mem[law.M_XI + j - 10] += sign * h
            assert law.pid_eval(s, sd, sdd, ctrl.pid_row, ctrl._nom_row, mem, out) == law.OK
            taus.append(out[:3].copy())
        jac[:, j] = (taus[0] - taus[1]) / (2 * h)
    return jac


def axis_matrix(axis, p, speed, jac):
    """The linearised nominal axis model closed by the law's torque Jacobian, written out here from
    the vehicle model (docs/controller.md) and not from the gains rule."""
    idx, row = CHAINS[axis]
    k = jac[row, list(idx)]
    if axis == "surge":  # xi' = x - xd, (x - xd)' = u - ud, m11 u' = -d11 u + tau_u
        return np.array([[0, 1, 0], [0, 0, 1], k / p.m11 - np.array([0, 0, p.d11 / p.m11])])
    m, d, g = (p.m55, p.d55, p.G) if axis == "pitch" else (p.m66, p.d66, 0.0)
    kin = -speed if axis == "pitch" else speed  # z' = -u theta, y' = u psi
    return np.array([[0, 1, 0, 0], [0, 0, kin, 0], [0, 0, 0, 1], k / m - np.array([0, 0, g / m, d / m])])


@pytest.mark.parametrize("vehicle, speed", [(PAPER, 2.0), (PAPER, 10.0), (REMUS, 1.5)])
@pytest.mark.parametrize("axis", list(CHAINS))
def test_the_gains_place_the_documented_poles_on_the_linearised_nominal_model(vehicle, speed, axis):
    settings = PidSettings()
    ctrl = PidController(vehicle, settings)
    bandwidth = {"surge": settings.surge_bandwidth_radps, "pitch": settings.pitch_bandwidth_radps,
                 "yaw": settings.yaw_bandwidth_radps}[axis]
    poles = np.sort(np.linalg.eigvals(axis_matrix(axis, vehicle, speed, torque_jacobian(ctrl, speed))).real)
    documented = np.sort(-np.array(chain_poles(bandwidth, settings.loop_ratio, len(CHAINS[axis][0]))))
    assert poles == pytest.approx(documented, rel=1e-5, abs=1e-7)


@pytest.mark.parametrize("vehicle, speed", [(PAPER, 2.0), (REMUS, 1.5)])
def test_the_whole_coupled_nominal_model_is_stable_under_the_pid(vehicle, speed):
    """All ten states and the three integrals, sway and heave included (what the rule leaves out)."""
    ctrl = PidController(vehicle)
    jac = torque_jacobian(ctrl, speed)
    s0, _, _ = trim(speed)
    nom = np.array([getattr(vehicle, n) for n in vehicle.names()])
    tau0 = np.array([vehicle.d11 * speed, 0.0, 0.0])
    a, h = np.zeros((13, 13)), 1e-6
    for j in range(13):
        cols = []
        for sign in (1.0, -1.0):
            x = np.concatenate([s0, np.zeros(3)])
            x[j] += sign * h
            tau = tau0 + jac @ (x - np.concatenate([s0, np.zeros(3)]))
            rate = np.zeros(10)
            plant_rate(x[:10], tau[0], tau[1], tau[2], nom, 0.0, 0.0, 0.0, rate)
            rate[0] -= speed  # relative to the reference, which moves north at the trim speed
            cols.append(np.concatenate([rate, [x[0], x[2] - 20.0, x[1]]]))  # integrals: along, below, cross
        a[:, j] = (cols[0] - cols[1]) / (2 * h)
    assert np.linalg.eigvals(a).real.max() < -1e-3


@pytest.mark.parametrize("scenario, bound_1m, bound_01m", [("line", 80.0, 120.0), ("depth_step", 60.0, 100.0),
                                                            ("paper", 200.0, 230.0)])
def test_the_pid_settles_on_the_paper_vehicle_with_the_actuator_limits_on(scenario, bound_1m, bound_01m):
    s = run_scenario(scenario, controller="pid", actuator_limits=True, record_estimates=False).summary
    assert s["settle_time_1m_s"] is not None and s["settle_time_1m_s"] < bound_1m
    assert s["settle_time_0p1m_s"] is not None and s["settle_time_0p1m_s"] < bound_01m
    assert s["final_position_error_m"] < 0.05
    assert s["max_pitch_rad"] < PidSettings().pitch_max_rad + 0.1


def test_anti_windup_keeps_the_overshoot_of_a_saturated_depth_change_small():
    """A 40 m depth change holds the pitch command at its limit for tens of seconds: without the
    clamping the depth integral winds up and the vehicle overshoots by about 34 m (measured)."""
    sc = replace(get_scenario("line"), vehicle_initial_state=(0.0, 0.0, -20.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0),
                 duration_s=200.0)
    res = run_scenario(sc, controller="pid", actuator_limits=True, record_estimates=False)
    overshoot = max(s[2] - r[2] for s, r in zip(res.states, res.refs))  # below the reference
    assert 0.0 < overshoot < 5.0
    assert res.summary["adaptation_frozen_steps"] > 1000  # the integrals were held while it saturated
    assert res.summary["settle_time_1m_s"] < 120.0


def test_an_input_the_pid_refuses_raises_as_the_adaptive_controller_does():
    ctrl = PidController(PAPER)
    s, sd, sdd = trim(2.0)
    ref = ReferenceSample(tuple(sd), tuple(sdd))
    with pytest.raises(ControllerInputError, match="pitch 1.450 rad is beyond the singularity guard"):
        ctrl.step(tuple(s[:3]) + (1.45,) + tuple(s[4:]), ref, 0.01)
    with pytest.raises(ControllerInputError, match="state.u is not finite"):
        ctrl.step(tuple(s[:5]) + (float("nan"),) + tuple(s[6:]), ref, 0.01)
    assert not ctrl.pid_mem[law.M_XI:law.M_XI + 3].any()


def coupled_layout() -> ActuatorLayout:
    thr = list(default_layout().thrusters)
    thr[3] = Thruster("bow_lateral", thr[3].position, thr[3].direction, -3000.0, 3000.0)
    return ActuatorLayout(thrusters=tuple(thr))


SUMMARY_KEYS = ("duration_s", "steps", "adaptation_frozen_steps",
                *(m for m in METRICS if m != "steps_in_python"))
WHOLE_RUNS = {
    "line, limits on": dict(scenario="line", duration=30.0, actuator_limits=True),
    "paper, limits off": dict(scenario="paper", duration=20.0),
    "paper, limits on, coupled layout": dict(scenario="paper", duration=20.0, actuator_limits=True,
                                              layout=coupled_layout()),
}


@pytest.mark.parametrize("case", list(WHOLE_RUNS))
def test_the_batch_flies_the_pid_as_the_scalar_loop_does_bit_for_bit(case):
    kwargs = WHOLE_RUNS[case]
    setup = batch.prepare(controller="pid", **kwargs)
    assert isinstance(setup, batch.RunSetup), setup
    (out,), _ = batch.fly([setup])
    scalar = run_scenario(controller="pid", simulator="scalar", **kwargs).summary
    auto = run_scenario(controller="pid", **kwargs).summary
    assert not out.failed
    assert {k: out.summary[k] for k in SUMMARY_KEYS if k in out.summary} == \
        {k: scalar[k] for k in SUMMARY_KEYS if k in out.summary}
    assert {k: auto[k] for k in SUMMARY_KEYS} == {k: scalar[k] for k in SUMMARY_KEYS}
    if case.endswith("coupled layout"):
        assert auto["steps_in_python"] > 0  # the active-set solver's steps: Python allocates, the law goes on


def test_pid_campaign_rows_of_the_batch_equal_the_scalar_rows():
    spec = spec_from_dict({
        "runs": 4, "seed": 3, "scenario": "paper", "duration_s": 8.0, "controller": {"kind": "pid"},
        "inputs": {"current_speed_mps": {"uniform": [0.0, 0.3]}, "current_direction_deg": {"uniform": [0, 360]},
                   "offset_north_m": {"uniform": [-30.0, 30.0]}, "heading_error_deg": {"uniform": [-180, 180]},
                   "plant_factors": {"m11": {"uniform": [0.8, 1.2]}, "d66": {"uniform": [0.7, 1.4]}},
                   "nav_sigma": {"x": 0.002, "psi": {"loguniform": [1.0e-4, 1.0e-2]}},
                   "actuator_limits": {"choice": [True, False]}}})
    rows = fly_chunk(spec, list(range(spec.runs)))
    assert [r["simulator"] for r in rows] == ["batch"] * spec.runs
    for row in rows:
        scalar = fly_run(spec, row["run_id"])
        drop = ("simulator", "steps_in_python")
        assert {k: v for k, v in row.items() if k not in drop} == {k: v for k, v in scalar.items() if k not in drop}


def test_the_pid_baseline_is_the_same_draws_flown_by_the_pid():
    spec = spec_from_dict({"runs": 3, "baseline": ["paper", "pid"], "controller": {"current_compensation": True},
                           "inputs": {"heading_error_deg": {"uniform": [-45, 45]}}})
    assert spec.baselines() == ("paper", "pid")
    base = spec.baseline_spec("pid")
    assert (base.controller_kind, base.current_compensation, base.baseline) == ("pid", False, None)
    assert base.actuator_aware == spec.actuator_aware
    assert [base.sample(i) for i in range(3)] == [spec.sample(i) for i in range(3)]


def test_a_controller_kind_the_daemon_does_not_know_is_refused_naming_the_file_and_key(tmp_path):
    path = tmp_path / "vehicle.yaml"
    path.write_text("controller:\n  kind: pd\n")
    with pytest.raises(ConfigError, match=r"vehicle\.yaml: controller\.kind: expected one of saturated, "
                                          r"unsaturated, pid, got 'pd'"):
        load_config(path)
    path.write_text("controller:\n  kind: pid\n")
    assert load_config(path).controller_kind == "pid"


@pytest.mark.parametrize("data, key", [({"loop_ratio": 1.0}, "pid.loop_ratio"), ({"pitch_max_rad": 1.5}, "pid.pitch_max_rad"),
                                       ({"bandwidth": 1.0}, "pid.bandwidth: unknown setting")])
def test_bad_pid_settings_name_the_setting(data, key):
    with pytest.raises(ConfigError, match=key):
        PidSettings.from_dict(data)
