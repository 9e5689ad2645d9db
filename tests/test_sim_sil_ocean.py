"""Software in the loop in a real ocean: the bridge applies the same current and navigation errors
as the in-process harness, so the daemon flies what the harness flies (within the CAN resolution)."""

import csv
import json
import math
import subprocess
import sys

from autopilot.sim.harness import run_scenario
from autopilot.sim.navigation_errors import from_choice
from autopilot.sim.ocean import Current
from autopilot.sim.sil import run_sil

#: long enough for the paper scenario to converge (below 0.1 m after 55 s in still water)
DURATION_S = 60.0


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_sil_paper_with_current_and_nav_noise_lands_within_1cm_of_in_process(tmp_path):
    current = Current.parse("0.2@45")
    # the same controller on both sides: the daemon's default is actuator-aware
    sil = run_sil(scenario="paper", out=tmp_path, duration=DURATION_S, plot=False, current=current,
                  nav_errors=from_choice("default", seed=11), overrides={"controller.actuator_aware": True})
    ref = run_scenario("paper", plant="fmu", duration=DURATION_S, record_estimates=False, current=current,
                       actuator_limits=True, actuator_aware=True, nav_errors=from_choice("default", seed=11))
    assert sil.ok
    rows = _rows(tmp_path / "timeseries.csv")
    assert len(rows) == len(ref.states)
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], s[:3]) for r, s in zip(rows, ref.states))
    assert gap < 0.01
    # the daemon was given the same navigation errors (the nav solution differs by the plant gap only)
    nav_gap = max(math.dist([float(r[k]) for k in ("x_nav", "y_nav", "z_nav")], n[:3]) for r, n in zip(rows, ref.navs))
    assert nav_gap < 0.01
    assert max(abs(float(r["z_nav"]) - float(r["z"])) for r in rows) > 0.03  # and the errors are there
    s = json.loads((tmp_path / "summary.json").read_text())
    assert abs(s["steady_error_m"] - ref.summary["steady_error_m"]) < 0.01
    assert s["current"] == {"speed_mps": 0.2, "direction_deg": 45.0}
    assert s["nav_noise"] == {"model": "default", "seed": 11}
    assert s["thruster_dynamics"] is None and s["actuator_limits"] is True
    # the current is felt: the in-process run without it ends elsewhere
    calm = run_scenario("paper", plant="fmu", duration=DURATION_S, record_estimates=False, actuator_limits=True,
                        actuator_aware=True, nav_errors=from_choice("default", seed=11))
    assert math.dist(calm.states[-1][:3], ref.states[-1][:3]) > 0.05


def test_sil_refuses_actuator_limits_off(tmp_path):
    p = subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", "--loop", "daemon", "--scenario", "line",
                        "--actuator-limits", "off", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and "--actuator-limits off" in p.stderr
