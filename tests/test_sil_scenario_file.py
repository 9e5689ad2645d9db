"""``auv-sim run --loop daemon`` takes the scenario YAML files the in-process loop takes (issue 12 part 6)."""

from __future__ import annotations

import csv
import json
import math

import yaml

from autopilot.sim.cli import main
from autopilot.sim.harness import run_scenario

#: a commanded straight run the vehicle starts 2 m beside, in a cross current: the file's own
#: reference, start and current must all reach the daemon and the bridge
SCENARIO = {
    "name": "beside_line", "description": "2 m off a commanded line, in a cross current", "duration_s": 8,
    "reference": {"kind": "commanded", "initial_state": [0, 0, 20, 0, 0, 2, 0, 0, 0, 0], "speed_mps": 2.0},
    "vehicle_initial_state": [0, 2, 20, 0, 0, 2, 0, 0, 0, 0],
    "current": {"speed_mps": 0.2, "direction_deg": 90},
}


def test_daemon_loop_flies_a_scenario_file_like_in_process(tmp_path, capsys):
    path = tmp_path / "beside_line.yaml"
    path.write_text(yaml.safe_dump(SCENARIO), encoding="utf-8")
    out = tmp_path / "sil"
    assert main(["run", "--loop", "daemon", "--scenario", str(path), "--out", str(out), "--no-plot",
                 "--no-mcap"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "beside_line" and summary["current"]["direction_deg"] == 90.0
    ref = run_scenario(str(path), plant="fmu", record_estimates=False, actuator_limits=True, actuator_aware=True)
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(ref.states) == 800
    assert abs(float(rows[0]["y"]) - 2.0) < 1e-9  # the file's start, not the paper's
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], s[:3]) for r, s in zip(rows, ref.states))
    assert gap < 0.01
    assert abs(float(rows[-1]["y_d"])) < 1e-9 and float(rows[-1]["x_d"]) > 15  # the file's reference


def test_daemon_loop_names_a_bad_scenario_file_key(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(SCENARIO | {"duration_s": -1}), encoding="utf-8")
    assert main(["run", "--loop", "daemon", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "duration_s" in capsys.readouterr().err
