"""The campaign file: schema errors name the key; sampling depends on (seed, run id, input) alone;
a run's sampled inputs reach the harness; a failing run is a row. No Dask here (see test_campaign_dask.py)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest
import yaml

from autopilot.campaign import cli
from autopilot.campaign.fly import fly_run, run_arguments
from autopilot.campaign.spec import load_spec, spec_from_dict
from autopilot.core.params import ConfigError
from autopilot.sim.scenarios import SCENARIOS

EXAMPLES = Path(cli.__file__).with_name("examples")


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "campaign.yaml"
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


@pytest.mark.parametrize("body, key", [
    ("runs: 3\nscenaro: paper\n", "scenaro: unknown key"),
    ("scenario: paper\n", "runs: missing"),
    ("runs: 0\n", "runs: must be >= 1"),
    ("runs: 2\nscenario: nowhere\n", "scenario:"),
    ("runs: 2\nmission: no_such.yaml\n", "mission: no such file"),
    ("runs: 2\nplant: matlab\n", "plant: expected one of"),
    ("runs: 2\ncontroller: {gains: {k9: 1}}\n", "controller.gains.k9"),
    ("runs: 2\ninputs: {wind_mps: 3}\n", "inputs.wind_mps: unknown key"),
    ("runs: 2\ninputs: {estimate_factor: {uniform: [2, 1]}}\n", "inputs.estimate_factor.uniform"),
    ("runs: 2\ninputs: {estimate_factor: {gauss: [1, 2]}}\n", "inputs.estimate_factor.gauss: unknown distribution"),
    ("runs: 2\ninputs: {current_speed_mps: {normal: [0.1, -1]}}\n", "inputs.current_speed_mps.normal[1]"),
    ("runs: 2\ninputs: {offset_north_m: {loguniform: [0, 3]}}\n", "inputs.offset_north_m.loguniform[0]"),
    ("runs: 2\ninputs: {plant_factors: {m12: 1.0}}\n", "inputs.plant_factors.m12: unknown key"),
    ("runs: 2\ninputs: {nav_sigma: {x: {choice: []}}}\n", "inputs.nav_sigma.x.choice"),
    ("runs: 2\ninputs: {estimate_factors: {m11: abc}}\n", "inputs.estimate_factors.m11"),
    ("runs: 2\ninputs: {actuator_limits: {uniform: [0, 1]}}\n", "inputs.actuator_limits.uniform"),
    ("runs: 2\ninputs: {heading_error_deg: {uniform: [0, .inf]}}\n", "inputs.heading_error_deg.uniform[1]"),
    ("runs: 2\nconverged_below_m: 0\n", "converged_below_m: must be"),
    ("runs: 2\nconverged_within_1m_by_s: -3\n", "converged_within_1m_by_s: must be"),
    ("runs: 2\nthrusters: {time_constant_s: -0.1}\n", "thrusters.time_constant_s"),
    ("runs: 2\nthrusters: {rate_limit: [1, 2]}\n", "thrusters.rate_limit"),
    ("runs: 2\nthrusters: {lag: 1}\n", "thrusters.lag: unknown key"),
    ("runs: 2\ncurrent_variation: {period_s: 600, speed_amplitude_fraction: 1.5}\n",
     "current_variation.speed_amplitude_fraction"),
    ("runs: 2\ncurrent_variation: {period_s: 5}\n", "current_variation"),
    ("runs: 2\nbaseline: pd\n", "baseline: expected one of"),
    ("runs: 2\nbaseline: [pid, pd]\n", "baseline[1]: expected one of"),
    ("runs: 2\nbaseline: [pid, pid]\n", "baseline: a baseline listed twice"),
    ("runs: 2\ncontroller: {kind: pd}\n", "controller.kind: expected one of saturated, unsaturated, pid"),
])
def test_schema_errors_name_the_key(tmp_path, body, key):
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_spec(path)
    assert key in str(err.value) and str(path) in str(err.value)


def test_cli_refuses_a_bad_file_with_exit_2_naming_the_key(tmp_path, capsys):
    path = write(tmp_path, "runs: 2\ninputs: {current_speed_mps: {uniform: [0.3]}}\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "inputs.current_speed_mps.uniform" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.yaml")))
def test_examples_load(name):
    spec = load_spec(EXAMPLES / name)
    assert spec.runs >= 1 and spec.inputs


def test_default_example_is_what_run_documents():
    assert cli.DEFAULT_SPEC.exists() and cli.build_parser().parse_args(["run", "--out", "x"]).spec == str(cli.DEFAULT_SPEC)


SAMPLED = {
    "runs": 50, "seed": 7,
    "inputs": {
        "estimate_factor": {"loguniform": [0.4, 2.0]},
        "current_speed_mps": {"uniform": [0.0, 0.3]},
        "current_direction_deg": {"choice": [0, 90, 180, 270]},
        "offset_north_m": {"normal": [0.0, 10.0]},
        "heading_error_deg": 30.0,
        "actuator_limits": {"choice": [True, False]},
        "plant_factors": {"m11": {"uniform": [0.8, 1.2]}},
    },
}


def test_samples_stay_in_their_distributions():
    spec = spec_from_dict(SAMPLED)
    rows = [spec.sample(i) for i in range(spec.runs)]
    assert all(0.4 <= r["estimate_factor"] <= 2.0 for r in rows)
    assert all(0.0 <= r["current_speed_mps"] <= 0.3 for r in rows)
    assert {r["current_direction_deg"] for r in rows} == {0.0, 90.0, 180.0, 270.0}
    assert {r["actuator_limits"] for r in rows} == {True, False}
    assert all(r["heading_error_deg"] == 30.0 for r in rows)
    assert len({r["offset_north_m"] for r in rows}) == spec.runs  # drawn, not repeated


def test_a_runs_values_depend_on_seed_run_and_input_name_only():
    spec = spec_from_dict(SAMPLED)
    fewer = dict(SAMPLED, runs=3, inputs={"current_speed_mps": SAMPLED["inputs"]["current_speed_mps"]})
    small = spec_from_dict(fewer)
    for i in range(3):  # other inputs and the run count do not change a value
        assert small.sample(i)["current_speed_mps"] == spec.sample(i)["current_speed_mps"]
    assert spec.sample(4) == spec_from_dict(SAMPLED).sample(4)
    other_seed = spec.with_overrides(seed=8)
    assert other_seed.sample(4)["current_speed_mps"] != spec.sample(4)["current_speed_mps"]
    assert spec.sample(4)["current_speed_mps"] != spec.sample(5)["current_speed_mps"]


def test_sampled_inputs_reach_the_harness():
    spec = spec_from_dict({
        "runs": 2, "scenario": "line",
        "inputs": {"plant_factors": {"m11": 1.25}, "offset_north_m": 3.0, "offset_down_m": -2.0,
                   "heading_error_deg": 90.0, "current_speed_mps": 0.2, "current_direction_deg": 45.0,
                   "estimate_factor": 0.7, "estimate_factors": {"d11": 1.5}, "nav_sigma": {"psi": 0.01},
                   "actuator_limits": False},
    })
    kw = run_arguments(spec, 1)
    base = SCENARIOS["line"]
    sc = kw["scenario"]
    assert sc.plant.m11 == 1.25 * base.plant.m11 and sc.plant.m22 == base.plant.m22
    assert sc.vehicle_initial_state[0] == base.vehicle_initial_state[0] + 3.0
    assert sc.vehicle_initial_state[2] == base.vehicle_initial_state[2] - 2.0
    assert sc.vehicle_initial_state[4] == pytest.approx(base.vehicle_initial_state[4] + math.pi / 2)
    assert (kw["current"].speed_mps, kw["current"].direction_deg) == (0.2, 45.0)
    surge = kw["initial_estimates"][0]  # m11, m22, m33, d11, m66
    assert surge[0] == 0.7 * base.nominal.m11 and surge[3] == 1.5 * base.nominal.d11
    assert kw["nav_errors"].model.signals[4].noise == 0.01 and kw["nav_errors"].model.signals[0].noise == 0.0
    assert kw["nav_errors"].seed == spec.run_seed(1)
    assert kw["actuator_limits"] is False and kw["actuator_aware"] is False  # auto follows the limits


def test_a_nan_parameter_is_a_failed_row_not_an_exception():
    spec = spec_from_dict({"runs": 1, "duration_s": 1.0, "inputs": {"plant_factors": {"d55": {"fixed": float("nan")}}}})
    row = fly_run(spec, 0)
    assert "d55" in row["failure"] and row["converged"] is False
    assert row["final_position_error_m"] is None and math.isnan(row["plant_factor_d55"])


def test_a_mission_file_is_flown_by_waypoint_guidance(tmp_path):
    mission = Path(__file__).resolve().parents[1] / "mission" / "examples" / "box.yaml"
    path = write(tmp_path, f"runs: 1\nmission: {mission}\nduration_s: 2\n")
    kw = run_arguments(load_spec(path), 0)
    wps = kw["scenario"].reference_settings["waypoints"]
    assert kw["scenario"].reference_kind == "waypoints" and wps[0][:3] == (50.0, 0.0, 5.0)
    items = [it["waypoint"] for it in yaml.safe_load(mission.read_text())["items"] if "waypoint" in it]
    assert [(w["north"], w["east"], w["depth"]) for w in items] == [w[:3] for w in wps[:len(items)]]
    assert wps[-1][:3] == (0.0, 0.0, 0.0)  # the mission's return: the origin at the surface


def test_converged_means_settled_before_the_steady_window():
    from autopilot.campaign.fly import converged

    assert converged(55.0, 80.0) and converged(64.0, 80.0)
    assert not converged(75.0, 80.0)  # under 0.1 m only in its last 5 s: no evidence it stays
    assert not converged(None, 80.0)


def test_the_world_keys_reach_every_run():
    spec = spec_from_dict({"runs": 3, "seed": 2, "thrusters": {"time_constant_s": 0.1, "rate_limit": [0, 500, 0]},
                           "current_variation": {"period_s": 600, "speed_amplitude_fraction": 0.2,
                                                 "direction_amplitude_deg": 20},
                           "converged_below_m": 0.3,
                           "inputs": {"current_speed_mps": {"uniform": [0.1, 0.3]}}})
    for run_id in range(3):
        args = run_arguments(spec, run_id)
        speed = spec.sample(run_id)["current_speed_mps"]
        assert args["thrusters"].time_constant_s == 0.1 and args["thrusters"].rate_limit == (0.0, 500.0, 0.0)
        var = args["current"].variation
        assert var.period_s == 600 and var.speed_amplitude_mps == pytest.approx(0.2 * speed)
        assert var.direction_amplitude_deg == 20 and args["converged_below_m"] == 0.3


def test_convergence_is_judged_by_the_campaigns_bound_and_deadline():
    from autopilot.campaign.fly import row_metrics

    base = {"duration_s": 200.0, "final_position_error_m": 0.2, "steady_error_m": 0.2, "peak_tau_u_N": 1.0,
            "peak_tau_q_Nm": 1.0, "peak_tau_r_Nm": 1.0, "settle_time_0p1m_s": None}
    loose = spec_from_dict({"runs": 1, "converged_below_m": 0.3})
    strict = spec_from_dict({"runs": 1, "converged_below_m": 0.3, "converged_within_1m_by_s": 150})
    summary = dict(base, settle_time_converged_s=90.0, settle_time_1m_s=155.0)
    assert row_metrics(summary, loose)["converged"]       # within 0.3 m from 90 s on
    assert not row_metrics(summary, strict)["converged"]  # but not within 1 m by 150 s
    assert row_metrics(dict(summary, settle_time_1m_s=149.0), strict)["converged"]
    assert not row_metrics(dict(summary, settle_time_converged_s=170.0), loose)["converged"]  # after 160 s
    old = {k: v for k, v in summary.items() if k != "settle_time_converged_s"}  # a summary of before issue 19
    assert not row_metrics(old)["converged"]  # judged by its 0.1 m settle time, which never came


def test_the_paper_baseline_is_the_same_draws_with_the_papers_controller():
    spec = load_spec(EXAMPLES / "default.yaml")
    base = spec.paper_baseline()
    assert spec.baseline == "paper" and base.baseline is None
    assert (base.current_compensation, base.actuator_aware, dict(base.gains)) == (False, "off", {})
    assert [base.sample(i) for i in range(5)] == [spec.sample(i) for i in range(5)]
    assert [base.run_seed(i) for i in range(5)] == [spec.run_seed(i) for i in range(5)]
