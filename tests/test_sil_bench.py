"""``auv-bench sil`` reports the lock-step speed and a tick split that adds up."""

from __future__ import annotations

import json

from autopilot.benchmarks import sil as bench


def test_sil_bench_json(capsys):
    assert bench.main(["--json", "--duration", "3", "--repeat", "1", "--setups", "bridge,process"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["setups"]) == {"bridge", "process"} and "machine" in out
    for r in out["setups"].values():
        # the reported factor is the median of the runs (speed itself is the benchmark's to report,
        # not a test's: on a loaded 2-core machine lock step can fall below real time)
        assert r["runs"] == [r["realtime_factor"]] and r["realtime_factor"] > 0
        assert 0 < r["wait_ms"] < r["tick_ms"] and 0 < r["bridge_ms"] < r["tick_ms"]
        assert 0 < r["daemon_exec_ms"] < r["wait_ms"]  # the daemon's work is inside the bridge's wait
        assert len(r["runs"]) == 1
    sp = out["split"]
    parts = sp["compute_ms"] + sp["encoding_ms"] + sp["bridge_other_ms"] + sp["transport_ms"]
    assert sp["transport_ms"] == 0.0 or abs(parts - sp["tick_ms"]) < 1e-9
    assert 0 < sp["compute_ms"] < sp["tick_ms"] and 0 < sp["encoding_ms"] < sp["tick_ms"]
    assert out["target_met"] == (out["setups"]["bridge"]["realtime_factor"] >= 20.0)


def test_sil_bench_refuses_an_unknown_setup(capsys):
    import pytest

    with pytest.raises(SystemExit):
        bench.main(["--setups", "warp"])
