"""``auv-bench can`` runs and reports what the dispatcher and CI read."""

from __future__ import annotations

import json

from autopilot.benchmarks import can as bench


def test_bench_json_has_the_promised_keys(capsys):
    assert bench.main(["--json", "-n", "100", "--codec-reps", "50", "--no-vcan"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("codec_us", "hub_roundtrip_p50_ms", "hub_roundtrip_p99_ms", "machine"):
        assert key in out
    assert 0 < out["codec_us"] < 10_000
    assert 0 < out["hub_roundtrip_p50_ms"] <= out["hub_roundtrip_p99_ms"] < 1000
    assert out["hub_roundtrip_lost"] == 0 and out["hub_roundtrip_n"] == 100
    assert out["local_hub_roundtrip_lost"] == 0
    assert 0 < out["local_hub_roundtrip_p50_ms"] <= out["local_hub_roundtrip_p99_ms"] < 1000
    assert set(out["codec_us_by_group"]) == {"nav", "cmd", "status"}
    # the DroneCAN rows: both codecs per tick, and nav in -> RawCommand out through the hub
    assert 0 < out["dronecan_tick_us"] < 10_000 and 0 < out["dronecan_lib_tick_us"] < 100_000
    assert out["dronecan_hub_roundtrip_lost"] == 0
    assert 0 < out["dronecan_hub_roundtrip_p50_ms"] <= out["dronecan_hub_roundtrip_p99_ms"] < 1000


def test_bench_table(capsys):
    assert bench.main(["-n", "50", "--codec-reps", "20", "--no-vcan"]) == 0
    text = capsys.readouterr().out
    assert "codec" in text and "round trip" in text and "hub" in text and "python-can" in text
    assert "DroneCAN" in text and "dronecan package" in text
