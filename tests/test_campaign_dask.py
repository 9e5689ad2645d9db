"""Campaigns on a real Dask LocalCluster (2 worker processes, 127.0.0.1): the same table bit for bit
whatever the worker count and chunking, resume after SIGINT and SIGKILL of ``auv-campaign run``, a
worker process killed mid-campaign, replay equal to the row, a failing run recorded while the
campaign goes on. Runs are short (10 s of simulated time) so each test takes seconds."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from autopilot.campaign.executor import run_campaign
from autopilot.campaign.replay import replay
from autopilot.campaign.results import PARTS_DIR, part_files
from autopilot.campaign.spec import load_spec

RUNS = 8
SPEC = f"""\
name: dask-test
runs: {RUNS}
seed: 5
scenario: paper
duration_s: 10
chunk_size: 1
nav_model: default
inputs:
  estimate_factor: {{uniform: [0.4, 2.0]}}
  plant_factors: {{d11: {{choice: [0.9, 1.1, .nan]}}, m11: {{normal: [1.0, 0.05]}}}}
  current_speed_mps: {{uniform: [0.0, 0.3]}}
  current_direction_deg: {{uniform: [0, 360]}}
  offset_east_m: {{uniform: [-5, 5]}}
  heading_error_deg: {{uniform: [-30, 30]}}
  nav_sigma: {{psi: {{loguniform: [1.0e-4, 1.0e-2]}}}}
  actuator_limits: {{choice: [true, false]}}
"""


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("campaign") / "campaign.yaml"
    path.write_text(textwrap.dedent(SPEC), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    """The uninterrupted campaign on 2 workers: (directory, table)."""
    out = tmp_path_factory.mktemp("reference")
    table = run_campaign(load_spec(spec_file), out, workers=2)
    return out, table


def identical(a, b) -> bool:
    """Same schema and every value bit for bit (NaN equal to NaN when its bits are; nulls where nulls are)."""
    if a.schema != b.schema or a.num_rows != b.num_rows:
        return False
    for name in a.column_names:
        x, y = a.column(name).combine_chunks(), b.column(name).combine_chunks()
        if x.is_null().to_pylist() != y.is_null().to_pylist():
            return False
        if pa.types.is_floating(x.type):
            bits = [np.asarray(c.fill_null(0.0)).view(np.int64) for c in (x, y)]
            if not np.array_equal(*bits):
                return False
        elif x.to_pylist() != y.to_pylist():
            return False
    return True


def campaign_command(spec_file: Path, out: Path, *extra: str, report: bool = False) -> list[str]:
    return [sys.executable, "-m", "autopilot.campaign", "run", str(spec_file), "--out", str(out),
            *([] if report else ["--no-report"]), *extra]


def start_campaign(spec_file: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(campaign_command(spec_file, out, "--workers", "2"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_parts(out: Path, count: int, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not ((out / PARTS_DIR).exists() and len(part_files(out)) >= count):
        assert proc.poll() is None, f"campaign ended early: {proc.communicate()}"
        assert time.monotonic() < deadline, "no results written"
        time.sleep(0.05)


def resume(spec_file: Path, out: Path, report: bool = False) -> None:
    done = subprocess.run(campaign_command(spec_file, out, "--workers", "2", report=report), capture_output=True,
                          text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    # the compile a first campaign spends minutes on is said, and timed (cached here: loaded)
    assert re.search(r"compiled simulator (compiled|loaded from the cache) in \d+ s", done.stdout), done.stdout


def part_run_ids(out: Path) -> list[int]:
    return [i for p in part_files(out) for i in pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist()]


def test_reference_campaign_records_failures_and_goes_on(reference):
    _, table = reference
    rows = table.to_pylist()
    assert [r["run_id"] for r in rows] == list(range(RUNS))
    failed = [r for r in rows if r["failure"]]
    flown = [r for r in rows if not r["failure"]]
    assert failed and flown, "the seed should give both NaN and finite d11 draws"
    assert all("d11" in r["failure"] and r["final_position_error_m"] is None for r in failed)
    assert all(r["plant_factor_d11"] != r["plant_factor_d11"] for r in failed)  # NaN drawn: those fail
    assert all(r["final_position_error_m"] > 0 and r["peak_tau_u_N"] > 0 for r in flown)
    assert len({r["seed"] for r in rows}) == RUNS


def test_one_worker_and_another_chunking_give_the_same_rows_bit_for_bit(reference, spec_file, tmp_path):
    _, ref = reference
    spec = load_spec(spec_file).with_overrides(runs=7)  # a subset, chunked 3 + 3 + 1 on one worker
    from dataclasses import replace

    table = run_campaign(replace(spec, chunk_size=3), tmp_path, workers=1)
    assert identical(table, ref.slice(0, 7))


def test_resume_after_sigint_gives_the_uninterrupted_table(reference, spec_file, tmp_path):
    proc = start_campaign(spec_file, tmp_path)
    wait_for_parts(tmp_path, 2, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert 2 <= len(part_files(tmp_path)) < RUNS
    resume(spec_file, tmp_path, report=True)
    assert identical(pq.read_table(tmp_path / "results.parquet"), reference[1])
    assert sorted(part_run_ids(tmp_path)) == list(range(RUNS))  # nothing flown twice
    html = (tmp_path / "report.html").read_text()  # the worst runs re-flown on the campaign's workers
    assert "<h3>Re-flown</h3><img" in html


def test_resume_after_sigkill_gives_the_uninterrupted_table(reference, spec_file, tmp_path):
    proc = start_campaign(spec_file, tmp_path)
    wait_for_parts(tmp_path, 2, proc)
    children = psutil.Process(proc.pid).children(recursive=True)
    proc.kill()
    proc.communicate(timeout=30)
    _, alive = psutil.wait_procs(children, timeout=30)
    assert not alive, "the cluster's processes outlived the killed campaign"
    assert len(part_files(tmp_path)) < RUNS
    resume(spec_file, tmp_path)
    assert identical(pq.read_table(tmp_path / "results.parquet"), reference[1])
    assert sorted(part_run_ids(tmp_path)) == list(range(RUNS))


def worker_processes(pid: int) -> list[psutil.Process]:
    """The Dask worker processes of a LocalCluster (its nannies live in the campaign process and
    spawn one child each; the multiprocessing resource tracker is a child too, and is not a worker)."""
    return [p for p in psutil.Process(pid).children() if "spawn_main" in " ".join(p.cmdline())]


def test_a_killed_worker_costs_no_run_and_counts_none_twice(reference, spec_file, tmp_path):
    proc = start_campaign(spec_file, tmp_path)
    wait_for_parts(tmp_path, 1, proc)
    workers = worker_processes(proc.pid)
    assert workers, "no worker process found"
    victim = workers[0]
    victim.kill()
    victim.wait(timeout=30)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert len(part_files(tmp_path)) > 1
    assert sorted(part_run_ids(tmp_path)) == list(range(RUNS))  # each run written exactly once
    assert identical(pq.read_table(tmp_path / "results.parquet"), reference[1])


def test_replay_equals_the_row(reference, tmp_path):
    out, table = reference
    rows = table.to_pylist()
    flown = next(r for r in rows if not r["failure"])
    result = replay(out, flown["run_id"], tmp_path / "run", plot=False)
    assert result["mismatched"] == []
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["steady_error_m"] == flown["steady_error_m"]
    assert summary["peak_tau_r_Nm"] == flown["peak_tau_r_Nm"]
    assert summary["campaign"]["seed"] == flown["seed"]
    assert (tmp_path / "run" / "timeseries.csv").stat().st_size > 0
    failed = next(r for r in rows if r["failure"])
    assert replay(out, failed["run_id"], tmp_path / "failed", plot=False)["mismatched"] == []


def test_report_and_compare_are_self_contained(reference, tmp_path):
    from autopilot.campaign.report import write_compare, write_report

    out, table = reference
    html = write_report(out, refly=False).read_text()
    conv = sum(table.column("converged").to_pylist())
    assert f"{conv} of {RUNS} runs converged" in html
    assert html.count("data:image/png;base64,") >= 2 and "src=\"http" not in html
    assert f"auv-campaign replay {out}" in html
    cmp_html = write_compare(out, out, tmp_path / "c.html").read_text()
    assert "same seed and inputs" in cmp_html and "only in A</td><td class=\"\">0" in cmp_html


def test_an_existing_cluster_given_by_scheduler_address(reference, spec_file, tmp_path):
    """``dask scheduler`` + ``dask worker`` as the README starts them (on 127.0.0.1), then ``--scheduler``."""
    dask_cli = Path(sys.executable).with_name("dask")
    sched = subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", "0",
                              "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(tmp_path / "s.json")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "s.json").exists():
            assert time.monotonic() < deadline and sched.poll() is None, "dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but give its writer a moment to close it
        address = json.loads((tmp_path / "s.json").read_text())["address"]
        worker = subprocess.Popen([str(dask_cli), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                   "--host", "127.0.0.1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        done = subprocess.run(campaign_command(spec_file, tmp_path / "out", "--scheduler", address, "--runs", "3"),
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert identical(pq.read_table(tmp_path / "out" / "results.parquet"), reference[1].slice(0, 3))
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                p.wait(timeout=30)


def test_a_chunk_whose_workers_keep_dying_is_left_for_the_next_run(reference, spec_file, tmp_path):
    """With retries off (allowed-failures 0) a killed worker's chunks fail as tasks: the campaign
    finishes the others and exits 1 naming the runs, which stay missing (resume flies the missing
    runs: the SIGINT / SIGKILL tests)."""
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0")
    proc = subprocess.Popen(campaign_command(spec_file, tmp_path, "--workers", "2"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    wait_for_parts(tmp_path, 1, proc)
    victim = worker_processes(proc.pid)[0]
    victim.kill()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "runs not flown" in err and "the same command retries them" in err
    written = part_run_ids(tmp_path)
    assert len(written) == len(set(written)) < RUNS
    assert len(written) >= 2, "the chunks of the surviving worker should have been flown"
