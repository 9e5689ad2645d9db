"""Issue 11 in software in the loop: ``paper`` in a current with ``--nav-noise default``, the daemon over
the hub within 1 cm of the in-process run with the same seed, with the controller's current
compensation on (the daemon's adaptive current estimate) as well as off."""

from __future__ import annotations

import json
import math

from autopilot.sim.harness import run_scenario
from autopilot.sim.navigation_errors import from_choice
from autopilot.sim.ocean import Current
from autopilot.sim.sil_compare import compare_loops

DURATION_S = 60.0
CURRENT = "0.3@135"  # issue 11's compensation figures: 0.3 m/s


def test_sil_with_current_compensation_lands_within_1cm_of_in_process(tmp_path):
    r = compare_loops(tmp_path, "paper", Current.parse(CURRENT), "default", 11, current_compensation=True,
                      duration_s=DURATION_S)
    assert r["sil_ok"] and r["ticks"]["sil"] == r["ticks"]["in_process"] == 6000
    assert r["max_position_gap_m"] < 0.01
    assert abs(r["sil"]["steady_error_m"] - r["in_process"]["steady_error_m"]) < 0.01
    for k, v in r["in_process"]["command_rms_change"].items():
        assert math.isclose(r["sil"]["command_rms_change"][k], v, rel_tol=0.01), k
    saved = json.loads((tmp_path / "sil_vs_in_process.json").read_text())
    assert saved["current_compensation"] is True and (tmp_path / "sil_vs_in_process.png").stat().st_size > 10_000
    # the daemon did compensate: the same run without it is far from the SIL's (more than 10x the gap)
    off = run_scenario("paper", plant="fmu", duration=DURATION_S, record_estimates=False,
                       current=Current.parse(CURRENT), actuator_limits=True, actuator_aware=True,
                       current_compensation=False, nav_errors=from_choice("default", seed=11))
    with open(tmp_path / "sil" / "timeseries.csv") as fh:
        import csv

        sil_rows = list(csv.DictReader(fh))
    apart = max(math.dist([float(row[k]) for k in ("x", "y", "z")], s[:3]) for row, s in zip(sil_rows, off.states))
    assert apart > 10 * max(r["max_position_gap_m"], 0.005)
