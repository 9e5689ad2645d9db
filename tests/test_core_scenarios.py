"""Closed-loop results of the named scenarios against spec H and the control-core issue."""

import math

import pytest

from autopilot.sim.harness import run_scenario, settle_time
from autopilot.sim.scenarios import BOX_MISSION, SCENARIOS, get_scenario


@pytest.fixture(scope="module")
def paper_runs():
    return {kind: run_scenario("paper", controller=kind).summary for kind in ("saturated", "unsaturated")}


def test_paper_saturated_meets_the_issue_targets(paper_runs):
    s = paper_runs["saturated"]
    assert s["settle_time_1m_s"] < 50.0
    assert s["settle_time_0p1m_s"] < 62.0
    assert s["final_position_error_m"] < 0.02
    assert s["peak_tau_u_N"] < 12e3
    assert 0.1 <= s["estimate_ratio_min"] and s["estimate_ratio_max"] <= 4.0
    # Spec H, part 2: 43.6 / 55.0 s, 9337 N, 5826 N m, 12553 N m, estimates 0.40-1.83.
    assert s["settle_time_1m_s"] == pytest.approx(43.6, abs=1.0)
    assert s["peak_tau_r_Nm"] == pytest.approx(12553, rel=0.02)


def test_paper_unsaturated_converges_with_a_much_larger_surge_force(paper_runs):
    u, s = paper_runs["unsaturated"], paper_runs["saturated"]
    assert u["settle_time_0p1m_s"] is not None and u["final_position_error_m"] < 0.02
    assert u["peak_tau_u_N"] > 5 * s["peak_tau_u_N"]
    assert u["estimate_ratio_max"] <= 4.0 + 1e-12


@pytest.mark.parametrize("name", ["line", "helix", "depth_step"])
def test_generic_scenarios_converge_below_10cm_within_40s(name):
    s = run_scenario(name, record_estimates=False).summary
    assert s["settle_time_0p1m_s"] is not None and s["settle_time_0p1m_s"] < 40.0
    assert s["final_position_error_m"] < 0.03
    assert abs(s["final_heading_error_rad"]) < 1e-3 and abs(s["final_pitch_error_rad"]) < 1e-3


def test_box_mission_reaches_every_waypoint():
    res = run_scenario("box_mission", record_estimates=False)
    s = res.summary
    assert s["mission_items_total"] == len(BOX_MISSION)
    assert s["mission_complete"] and s["mission_items_reached"] == len(BOX_MISSION)
    assert [i for _, kind, i in res.waypoint_events] == list(range(len(BOX_MISSION)))
    err = [math.dist(a[:3], b[:3]) for a, b in zip(res.states, res.refs)]
    assert max(err[6000:]) < 0.1  # after the first 60 s (spec F.3)
    assert max(abs(r[5]) for r in res.refs) < 1.6  # reference speed held near the 1.5 m/s cruise
    # fly-by corners: within the 5.2 m cut of a right angle at 12.5 m everywhere (fly-over: 15-21 m)
    assert s["plan_deviation_max_m"] < 6.0 and s["plan_deviation_rms_m"] < 2.0


def test_a_waypoint_off_the_path_is_reported_missed_not_reached():
    from dataclasses import replace

    base = SCENARIOS["box_mission"]
    # A tiny acceptance radius on the third waypoint, flown over (turn_radius_m 0: no fly-by corner
    # cut to count): the reference switches past it (along-track), the vehicle does not enter it.
    wps = [list(w) for w in BOX_MISSION]
    wps[2][3] = 0.05
    sc = replace(base, reference_settings={"waypoints": wps, "guidance": {"turn_radius_m": 0.0}}, duration_s=200.0)
    res = run_scenario(sc, record_estimates=False)
    kinds = {i: kind for _, kind, i in res.waypoint_events}
    assert kinds[2] == "missed"
    assert kinds[0] == kinds[1] == kinds[3] == "reached"


def test_settle_time_definition():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    assert settle_time(t, [5, 2, 0.5, 0.5, 0.5], 1.0) == 2.0
    assert settle_time(t, [5, 0.5, 2, 0.5, 0.5], 1.0) == 3.0
    assert settle_time(t, [0.5] * 5, 1.0) == 0.0
    assert settle_time(t, [0.5, 0.5, 0.5, 0.5, 2], 1.0) is None


def test_scenario_yaml_file(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        "name: mine\nduration_s: 30\nestimate_factor: 0.5\n"
        "vehicle_initial_state: [-2, 3, 9, 0, 0, 1, 0, 0, 0, 0]\n"
        "reference:\n  kind: commanded\n  speed_mps: 1.5\n  initial_state: [0, 0, 10, 0, 0, 1.5, 0, 0, 0, 0]\n"
    )
    sc = get_scenario(str(path))
    assert sc.name == "mine" and sc.duration_s == 30 and sc.estimate_factor == 0.5
    s = run_scenario(sc, record_estimates=False).summary
    assert s["steps"] == 3000 and s["final_position_error_m"] < 1.0


@pytest.mark.parametrize(
    "text, key",
    [("reference: {kind: paper}\n", "reference.initial_state"),
     ("reference: {kind: warp}\n", "reference.kind"),
     ("duration_s: -3\nreference: {kind: waypoints}\n", "duration_s"),
     ("plant: {m11: 1}\nreference: {kind: waypoints}\n", "plant.m22"),
     ("reference: {kind: commanded, speed: 2, initial_state: [0,0,0,0,0,1,0,0,0,0]}\n", "reference"),
     ("colour: red\nreference: {kind: waypoints}\n", "colour")],
)
def test_bad_scenario_files_are_refused_naming_the_key(tmp_path, text, key):
    from autopilot.core.params import ConfigError

    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        get_scenario(str(path))


@pytest.mark.parametrize("name", ["paper", "depth_step"])
def test_reference_does_not_depend_on_its_integration_step(name):
    """The harness integrates the reference with one RK4 step per period; the spec's 400 Hz agrees."""
    from autopilot.sim.harness import REFERENCE_MAX_STEP_S

    sc = get_scenario(name)
    fine, coarse = sc.make_reference(0.0025), sc.make_reference(REFERENCE_MAX_STEP_S)
    worst = 0.0
    for _ in range(int(sc.duration_s * 100)):
        a, b = fine.step(0.01).sd, coarse.step(0.01).sd
        worst = max(worst, math.dist(a[:3], b[:3]))
    assert worst < 1e-8  # the schedule switches (150 s, 100 s) are integrated exactly at either step
