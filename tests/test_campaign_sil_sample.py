"""``auv-campaign run SPEC --loop daemon --sample K``: K runs of a campaign through the real daemon, against
the same runs in-process (issue 10 part 7)."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from autopilot.campaign.cli import main
from autopilot.campaign.sil_sample import RESULT_FILE, draw
from autopilot.campaign.spec import load_spec

#: every kind of input the SIL takes; half the runs have actuator limits off, which it does not
SPEC = {
    "name": "silcheck", "runs": 8, "seed": 3, "scenario": "paper", "duration_s": 12, "rate_hz": 100,
    "plant": "python", "controller": {"kind": "saturated", "actuator_aware": "auto"},
    "inputs": {
        "estimate_factor": {"uniform": [0.4, 2.0]},
        "plant_factors": {"m11": {"uniform": [0.8, 1.2]}, "d66": {"uniform": [0.8, 1.2]}},
        "current_speed_mps": {"uniform": [0.1, 0.3]}, "current_direction_deg": {"uniform": [0.0, 360.0]},
        "offset_north_m": {"uniform": [-5.0, 5.0]}, "offset_east_m": {"uniform": [-5.0, 5.0]},
        "heading_error_deg": {"uniform": [-30.0, 30.0]},
        "nav_sigma": {"x": 0.002, "psi": {"loguniform": [1.0e-4, 1.0e-2]}},
        "actuator_limits": {"choice": [True, False]},
    },
}


def _write(tmp_path, spec) -> str:
    path = tmp_path / "campaign.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return str(path)


def test_sample_flies_in_sil_within_1cm_of_in_process(tmp_path, capsys):
    path = _write(tmp_path, SPEC)
    out = tmp_path / "camp"
    assert main(["run", path, "--loop", "daemon", "--sample", "2", "--out", str(out)]) == 0
    result = json.loads((out / RESULT_FILE).read_text())
    spec = load_spec(path)
    ids, skipped = draw(spec, 2)
    assert result["sample"] == ids and len(ids) == 2
    assert result["passed_over_not_flyable"] == skipped
    for run in result["runs"]:
        inputs = spec.sample(run["run_id"])
        assert inputs["actuator_limits"] is True and run["inputs"] == inputs
        assert run["ticks"]["sil"] == run["ticks"]["in_process"] == 1200
        assert run["sil_ok"] and run["sil"]["failure"] == ""
        assert run["max_position_gap_m"] < 0.01  # the same run: same plant, start, current, noise seed
        for metric, rel in run["relative_difference"].items():
            assert rel is None or rel < 1e-3, metric  # CAN resolution, not another run
        own = run["campaign_row"]  # the campaign's row, with its python plant, flown now (no results.parquet)
        assert own["source"] == "fly_run" and own["plant"] == "python"
        assert run["difference_to_campaign_row"]["final_position_error_m"] < 0.01
    # the sampled inputs reached the SIL: the two runs differ from each other much more than from their twins
    a, b = (r["sil"]["final_position_error_m"] for r in result["runs"])
    assert abs(a - b) > 100 * result["max_metric_difference"]["final_position_error_m"]["difference"]
    assert result["max_position_gap_m"] == max(r["max_position_gap_m"] for r in result["runs"])
    assert math.isfinite(result["max_position_gap_m"]) and result["converged_agree"]
    assert f"wrote {out / RESULT_FILE}" in capsys.readouterr().out


def test_draw_is_deterministic_and_leaves_out_runs_the_daemon_cannot_fly(tmp_path):
    spec = load_spec(_write(tmp_path, SPEC | {"runs": 40}))
    ids, skipped = draw(spec, 5)
    assert draw(spec, 5) == (ids, skipped) and len(set(ids)) == 5
    assert all(spec.sample(i)["actuator_limits"] for i in ids) and skipped > 0
    assert draw(spec.with_overrides(seed=4), 5)[0] != ids


def test_a_mission_campaign_sample_flies_the_mission_through_the_daemon(tmp_path):
    """The mission is uploaded to the daemon and flown by its own waypoint guidance, for the whole duration."""
    from pathlib import Path

    box = Path(__file__).resolve().parents[1] / "mission" / "examples" / "box.yaml"
    spec = {k: v for k, v in SPEC.items() if k != "scenario"} | {"mission": str(box), "duration_s": 30}
    spec["inputs"] = {k: SPEC["inputs"][k] for k in ("estimate_factor", "plant_factors", "offset_north_m",
                                                     "current_speed_mps", "current_direction_deg")}
    out = tmp_path / "camp"
    assert main(["run", _write(tmp_path, spec), "--loop", "daemon", "--sample", "1", "--out", str(out)]) == 0
    run = json.loads((out / RESULT_FILE).read_text())["runs"][0]
    assert run["ticks"]["sil"] == run["ticks"]["in_process"] == 3000
    assert run["max_position_gap_m"] < 0.01
    summary = json.loads((out / "sil" / f"run_{run['run_id']}" / "summary.json").read_text())
    assert summary["mission_items_total"] == 6 and summary["mission_complete"] is False  # uploaded, under way
    assert run["relative_difference"]["steady_error_m"] < 1e-3


@pytest.mark.parametrize("change, words", [
    ({"estimate_factors": {"m11": {"uniform": [0.5, 1.5]}}}, "estimate_factors"),
    ({"actuator_limits": False}, "actuator_limits false"),
])
def test_inputs_the_sil_cannot_take_are_refused_by_name(tmp_path, capsys, change, words):
    path = _write(tmp_path, SPEC | {"inputs": SPEC["inputs"] | change})
    assert main(["run", path, "--loop", "daemon", "--sample", "1", "--out", str(tmp_path / "o")]) == 2
    assert words in capsys.readouterr().err


def test_sample_flags_are_checked(tmp_path, capsys):
    path = _write(tmp_path, SPEC)
    assert main(["run", path, "--sample", "2", "--out", str(tmp_path / "o")]) == 2
    assert "--sample: only with --loop daemon" in capsys.readouterr().err
    assert main(["run", path, "--loop", "daemon", "--out", str(tmp_path / "o")]) == 2
    assert "--sample K" in capsys.readouterr().err
    assert main(["run", path, "--loop", "daemon", "--sample", "0", "--out", str(tmp_path / "o")]) == 2
    assert main(["run", path]) == 2
    assert "--out: required" in capsys.readouterr().err


def test_sample_reads_the_campaign_rows_of_a_flown_campaign(tmp_path):
    path = _write(tmp_path, SPEC | {"runs": 4, "duration_s": 6})
    out = tmp_path / "camp"
    assert main(["run", path, "--out", str(out), "--workers", "1", "--no-report"]) == 0
    assert main(["run", path, "--loop", "daemon", "--sample", "1", "--out", str(out)]) == 0
    run = json.loads((out / RESULT_FILE).read_text())["runs"][0]
    import pyarrow.parquet as pq

    row = next(r for r in pq.read_table(out / "results.parquet").to_pylist() if r["run_id"] == run["run_id"])
    assert run["campaign_row"]["source"] == "results.parquet"
    assert run["campaign_row"]["final_position_error_m"] == row["final_position_error_m"]
