"""The ``auv-sim`` command: files, columns and keys are a contract."""

import csv
import json
import subprocess
import sys

import pytest

from autopilot.sim.harness import CSV_COLUMNS

SUMMARY_KEYS = {
    "scenario", "controller", "plant", "loop", "duration_s", "control_rate_hz", "steps", "wall_time_s",
    "realtime_factor", "settle_time_1m_s", "settle_time_0p1m_s", "final_position_error_m",
    "final_heading_error_rad", "final_pitch_error_rad", "peak_tau_u_N", "peak_tau_q_Nm", "peak_tau_r_Nm",
    "estimate_ratio_min", "estimate_ratio_max",
    # the ocean and the vehicle as they are (issue 11)
    "steady_error_m", "command_rms_change", "current", "actuator_limits", "actuator_saturated_fraction",
    "nav_noise", "nav_position_error_rms_m", "thruster_dynamics",
}


def auv_sim(*args, **kw):
    return subprocess.run([sys.executable, "-m", "autopilot.sim.cli", *args], capture_output=True, text=True,
                          timeout=240, **kw)


def test_run_writes_summary_timeseries_and_plots(tmp_path):
    out = tmp_path / "run"
    p = auv_sim("run", "--scenario", "paper", "--plant", "python", "--duration", "3", "--rate", "50",
                "--estimate-factor", "0.5", "--controller", "unsaturated", "--out", str(out))
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["steps"] == 150 and summary["control_rate_hz"] == 50.0
    assert summary["controller"] == "unsaturated" and summary["plant"] == "python"
    assert summary["loop"] == "in-process"
    assert summary["settle_time_0p1m_s"] is None  # 3 s is far too short to converge: null, not a number
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == CSV_COLUMNS and len(rows) == 151
    # the actuators' output beside the demand: the unsaturated law asks for more than they can give
    from autopilot.core.allocation import default_layout

    capacity = default_layout().capacity()[0]
    j = rows[0].index("tau_u_applied")
    assert max(abs(float(r[j])) for r in rows[1:]) == pytest.approx(summary["peak_tau_u_applied_N"])
    assert summary["peak_tau_u_applied_N"] <= capacity + 1e-6 < summary["peak_tau_u_N"]
    assert rows[0][:11] == ["t", "x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"]
    assert float(rows[1][1]) == 30.0 and float(rows[1][13]) == 40.0  # x(0) = 30, zd(0) = 40
    for name in ("trajectory_3d", "trajectory_plan", "position_errors", "angle_errors", "torques", "estimates"):
        assert (out / f"{name}.png").stat().st_size > 5000


def test_without_out_each_run_gets_its_own_folder_and_says_which(tmp_path):
    runs = []
    for _ in range(2):  # two README examples in a row: runs/latest was overwritten by the second
        p = auv_sim("run", "--scenario", "line", "--plant", "python", "--duration", "1", "--no-plot", "--no-mcap",
                    cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        said = [line.removeprefix("auv-sim: writing ") for line in p.stdout.splitlines() if line.startswith("auv-sim: writing ")]
        assert len(said) == 1, p.stdout
        runs.append(said[0])
    assert runs[0] != runs[1] and all(r.startswith("runs/line-") for r in runs), runs
    for r in runs:
        assert (tmp_path / r / "summary.json").exists()


def test_no_plot_and_scenarios_listing(tmp_path):
    p = auv_sim("run", "--scenario", "line", "--plant", "python", "--duration", "1", "--no-plot",
                "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert not list(tmp_path.glob("*.png"))
    listing = auv_sim("scenarios").stdout
    for name in ("paper", "paper_ud5", "line", "helix", "depth_step"):
        assert name in listing


@pytest.mark.parametrize("args, needle", [
    (["--scenario", "nope"], "unknown name"),
    (["--scenario", "paper", "--rate", "0"], "rate"),
    (["--scenario", "paper", "--estimate-factor", "-1"], "estimate_factor"),
])
def test_bad_arguments_exit_2_with_a_reason(tmp_path, args, needle):
    p = auv_sim("run", *args, "--plant", "python", "--out", str(tmp_path))
    assert p.returncode == 2 and needle in p.stderr
