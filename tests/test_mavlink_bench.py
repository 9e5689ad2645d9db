"""The mission protocol benchmark runs and meets its target (1000 items < 1 s each way)."""

from __future__ import annotations

import json

from autopilot.benchmarks import mavlink as bench


def test_benchmark_json_and_target(capsys):
    assert bench.main(["--json", "--repeats", "3"]) == 0
    r = json.loads(capsys.readouterr().out)
    for k in ("upload_100_s", "download_100_s", "upload_1000_s", "download_1000_s"):
        assert isinstance(r[k], float) and r[k] > 0
    assert r["upload_100_s"] < r["upload_1000_s"]
    assert r["upload_1000_s"] < 1.0 and r["download_1000_s"] < 1.0, r
    assert r["machine"]["cpus"] >= 1


def test_benchmark_table(capsys):
    assert bench.main(["--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "1000" in out and "machine:" in out and "target" in out
