"""The closed loop co-simulated through the compiled FMU (fmpy) gives the Python plant's results."""

import json
import subprocess
import sys

from autopilot.sim.harness import run_scenario


def test_paper_scenario_through_the_fmu_matches_the_python_plant():
    fmu = run_scenario("paper", plant="fmu", record_estimates=True).summary
    py = run_scenario("paper", plant="python", record_estimates=True).summary
    assert fmu["plant"] == "fmu" and py["plant"] == "python"
    for key in ("settle_time_1m_s", "settle_time_0p1m_s", "steps", "duration_s"):
        assert fmu[key] == py[key], key
    for key in ("final_position_error_m", "max_position_error_m"):
        assert abs(fmu[key] - py[key]) < 1e-6, key
    for key in ("peak_tau_u_N", "peak_tau_q_Nm", "peak_tau_r_Nm", "estimate_ratio_min", "estimate_ratio_max",
                "final_heading_error_rad", "final_pitch_error_rad"):
        assert abs(fmu[key] - py[key]) <= 1e-6 * (1.0 + abs(py[key])), key


def test_auv_sim_default_plant_is_the_fmu(tmp_path):
    p = subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", "--scenario", "line", "--duration", "2",
                        "--no-plot", "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["plant"] == "fmu"
