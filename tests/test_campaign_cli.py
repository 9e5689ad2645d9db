"""``auv-campaign replay / report`` on a small campaign directory built without a cluster (the chunk
function and the part files the executor uses), and the progress line."""

from __future__ import annotations

import io
import json
import re

import pytest

from autopilot.campaign import cli
from autopilot.campaign.executor import Progress
from autopilot.campaign.fly import fly_chunk
from autopilot.campaign.results import merge, prepare_dir, write_part
from autopilot.campaign.spec import spec_from_dict

SPEC = {"runs": 3, "seed": 3, "scenario": "line", "duration_s": 6.0, "name": "cli-test",
        "inputs": {"estimate_factor": {"uniform": [0.5, 1.5]}, "offset_east_m": {"normal": [0.0, 2.0]},
                   "plant_factors": {"G": {"choice": [1.0, float("nan")]}}}}


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    spec = spec_from_dict(SPEC)
    prepare_dir(out, spec)
    write_part(out, spec, fly_chunk(spec, [2, 0]))
    write_part(out, spec, fly_chunk(spec, [1]))
    return out, merge(out, spec).to_pylist()


def test_replay_writes_the_auv_sim_outputs_and_says_they_equal_the_row(campaign_dir, tmp_path, capsys):
    out, rows = campaign_dir
    flown = next(r for r in rows if not r["failure"])
    run = tmp_path / "run"
    assert cli.main(["replay", str(out), str(flown["run_id"]), "--out", str(run)]) == 0
    assert "metrics equal the campaign's row" in capsys.readouterr().out
    for name in ("summary.json", "timeseries.csv", "trajectory_plan.png", "position_errors.png", "torques.png",
                 "run.mcap"):
        assert (run / name).stat().st_size > 0, name
    summary = json.loads((run / "summary.json").read_text())
    assert summary["final_position_error_m"] == flown["final_position_error_m"]
    assert summary["campaign"]["run_id"] == flown["run_id"]
    from autopilot.sim.cli import run_title  # the plots' title names the campaign and the run

    assert run_title(summary).endswith(f"campaign {out}, run {flown['run_id']}")


def test_replay_of_a_failed_run_shows_the_same_failure(campaign_dir, tmp_path, capsys):
    out, rows = campaign_dir
    failed = [r for r in rows if r["failure"]]
    assert failed, "seed 3 should draw a NaN G for some run"
    assert cli.main(["replay", str(out), str(failed[0]["run_id"]), "--out", str(tmp_path / "f"), "--no-plot"]) == 0
    assert json.loads((tmp_path / "f" / "summary.json").read_text())["failure"] == failed[0]["failure"]


def test_replay_refuses_a_run_id_outside_the_campaign(campaign_dir, tmp_path, capsys):
    out, _ = campaign_dir
    assert cli.main(["replay", str(out), "3", "--out", str(tmp_path / "x")]) == 2
    assert "RUN_ID" in capsys.readouterr().err


def test_replay_tells_when_the_row_differs(campaign_dir, tmp_path, capsys):
    """A tampered results table is caught: replay compares, it does not copy the row."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out, rows = campaign_dir
    tampered = tmp_path / "tampered"
    tampered.mkdir()
    (tampered / "campaign.json").write_text((out / "campaign.json").read_text())
    table = pq.read_table(out / "results.parquet")
    steady = table.column("steady_error_m").to_pylist()
    i = next(k for k, r in enumerate(rows) if not r["failure"])
    steady[i] = steady[i] * (1 + 1e-15) + 1e-12
    table = table.set_column(table.schema.get_field_index("steady_error_m"), "steady_error_m",
                             pa.array(steady, pa.float64()))
    pq.write_table(table, tampered / "results.parquet")
    assert cli.main(["replay", str(tampered), str(rows[i]["run_id"]), "--out", str(tmp_path / "r"), "--no-plot"]) == 1
    assert "steady_error_m" in capsys.readouterr().err


def test_a_directory_of_another_campaign_is_refused(campaign_dir):
    from autopilot.core.params import ConfigError

    out, _ = campaign_dir
    other = spec_from_dict(dict(SPEC, seed=4))
    with pytest.raises(ConfigError, match="different campaign.*seed"):
        prepare_dir(out, other)
    prepare_dir(out, spec_from_dict(dict(SPEC, runs=5)))  # more runs of the same campaign: a resume


def test_progress_line_shows_runs_rate_and_time_left():
    stream = io.StringIO()
    p = Progress(stream)
    p.start(total=10, already=4)
    p.t0 -= 2.0  # two seconds ago
    p.advance(2)
    line = stream.getvalue().strip().splitlines()[-1]
    assert "6/10 runs" in line and "runs/s" in line and "s left" in line
    rate = float(line.split("runs ")[1].split("runs/s")[0])
    assert 0.5 < rate <= 1.0  # 2 runs in just over 2 s, not counting the 4 done before


def test_the_report_counts_failures_of_one_kind_in_one_row_whatever_their_numbers():
    from autopilot.campaign.report import convergence_section

    base = {"converged": False, "steady_error_m": None, "settle_time_0p1m_s": None}
    base.update({m: None for m in ("settle_time_1m_s", "final_position_error_m", "peak_tau_u_N", "peak_tau_q_Nm",
                                   "peak_tau_r_Nm", "estimate_ratio_min", "estimate_ratio_max")})
    rows = [dict(base, failure=f"ControllerInputError: pitch {p:.3f} rad is beyond the singularity guard +-1.4 rad")
            for p in (-1.401, -1.402, 1.405)]
    rows.append(dict(base, failure="non-finite steady_error_m"))
    text = convergence_section(rows)
    cells = [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>.*?</td>", text)]
    kinds = dict(zip(cells[0:4:2], cells[1:4:2]))
    assert kinds == {"ControllerInputError: pitch # rad is beyond the singularity guard +-# rad": "3",
                     "non-finite steady_error_m": "1"}


def test_the_report_reads_at_a_glance(campaign_dir):
    """The worst-runs table leads with the replay command and what it ranks by, carries only the inputs
    that matter most, and the inputs that never vary are listed once, in the inputs section."""
    from autopilot.campaign.report import RANKING, inputs_section, render_report, top_inputs

    out, rows = campaign_dir
    spec = spec_from_dict({**SPEC, "inputs": {**SPEC["inputs"], "offset_north_m": 3.0}})  # one constant input
    page = render_report(spec, rows, out, refly=False)
    worst = page.split('<table class="worst">', 1)[1].split("</table>", 1)[0]
    headers = re.findall(r"<th[^>]*>([^<]*)</th>", worst)
    assert headers[:3] == ["replay", "ranked by", "run"], headers
    assert f"Worst first by {RANKING}" in page
    assert "offset_north_m" not in headers  # constant: in the inputs section, not in every row
    assert set(headers[6:]) == set(top_inputs(spec, rows)) and len(headers[6:]) <= 4
    assert "constant input" in inputs_section(spec) and "offset_north_m" in inputs_section(spec)
