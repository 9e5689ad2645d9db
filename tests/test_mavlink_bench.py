"""The mission protocol benchmark runs and reports its target (1000 items < 1 s each way): met or not,
which ``auv-bench mavlink`` says; a test does not fail on the machine's load."""

from __future__ import annotations

import json

from autopilot.benchmarks import mavlink as bench


def test_benchmark_json_and_target(capsys):
    assert bench.main(["--json", "--repeats", "3"]) == 0
    r = json.loads(capsys.readouterr().out)
    for k in ("upload_100_s", "download_100_s", "upload_1000_s", "download_1000_s"):
        assert isinstance(r[k], float) and r[k] > 0
    assert r["upload_100_s"] < r["upload_1000_s"]
    # the target is reported, not asserted (a wall-clock target on a loaded machine flakes): the
    # benchmark says whether it was met, consistently with its own figures
    assert r["meets_target"] == (max(r["upload_1000_s"], r["download_1000_s"]) < r["target_1000_s"]), r
    assert r["machine"]["cpus"] >= 1


def test_benchmark_table(capsys):
    assert bench.main(["--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "1000" in out and "machine:" in out and "target" in out
