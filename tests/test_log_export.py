"""``auv-log export``: a software-in-the-loop run's logs in one MCAP file, read back with the mcap reader."""

from __future__ import annotations

import csv
import json

import pytest
from mcap.reader import make_reader

from autopilot.logs.cli import main as auv_log
from autopilot.logs.export import RunClock, export_run


@pytest.fixture(scope="module")
def sil_run(tmp_path_factory):
    from autopilot.sim.sil import run_sil

    out = tmp_path_factory.mktemp("sil_run")
    run_sil(scenario="line", out=out, duration=4.0, plot=False)
    return out


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        msgs = [(ch.topic, m.log_time, json.loads(m.data)) for _, ch, m in reader.iter_messages(log_time_order=False)]
    return summary, msgs


def test_a_sil_run_exports_every_channel_in_time_order(sil_run, tmp_path):
    out = tmp_path / "run.mcap"
    counts = export_run(sil_run, out)
    summary, msgs = _messages(out)

    topics = {ch.topic for ch in summary.channels.values()}
    for t in ("/plant/state", "/reference", "/wrench/demanded", "/daemon/mode", "/daemon/wrench",
              "/can/NAV_X_U", "/can/CMD_THRUST_A", "/can/CMD_FIN", "/mavlink/HEARTBEAT", "/events"):
        assert t in topics
    for ch in summary.channels.values():           # every channel has a JSON schema of a flat object
        schema = summary.schemas[ch.schema_id]
        assert schema.encoding == "jsonschema" and ch.message_encoding == "json"
        assert json.loads(schema.data)["type"] == "object"

    times = [t for _, t, _ in msgs]
    assert times == sorted(times)                  # written in time order, whatever the sources' order
    by_topic = {}
    for topic, _, data in msgs:
        by_topic.setdefault(topic, []).append(data)
    assert {k: len(v) for k, v in by_topic.items()} == {k: v for k, v in counts.items() if v}

    with open(sil_run / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(by_topic["/plant/state"]) == len(rows)
    assert by_topic["/plant/state"][-1]["x"] == pytest.approx(float(rows[-1]["x"]))
    with open(sil_run / "can.log") as fh:
        cmd_frames = sum(1 for ln in fh if " 081#" in ln)
    assert len(by_topic["/can/CMD_THRUST_A"]) == cmd_frames > 300


def test_wall_clock_sources_land_on_the_runs_nav_time(sil_run, tmp_path):
    """Each NAV_TIME frame sits at the nav time it carries, although the capture is in wall time."""
    out = tmp_path / "run.mcap"
    export_run(sil_run, out)
    _, msgs = _messages(out)
    nav_times = [(t, d) for topic, t, d in msgs if topic == "/can/NAV_TIME"]
    assert len(nav_times) > 300
    for _, d in nav_times:
        assert d["t"] == pytest.approx(d["TimeOfValidity"], abs=1e-6)
    mode = [d for topic, _, d in msgs if topic == "/daemon/mode"]
    assert [m["mode"] for m in mode][:1] == ["IDLE"] and len(mode) < 10   # on changes, not every tick


def test_run_clock_interpolates_between_pairs_and_offsets_outside():
    clock = RunClock([100.0, 101.0, 102.0], [0.0, 10.0, 20.0])   # lock step: nav time 10x the wall clock
    assert clock.run_time(100.5) == pytest.approx(5.0)
    assert clock.ns(0.0) == 100_000_000_000
    assert RunClock([], []).ns(2.5) == 2_500_000_000


def test_export_of_a_folder_without_logs_is_a_clear_error(tmp_path, capsys):
    assert auv_log(["export", str(tmp_path)]) == 2
    assert "none of timeseries.csv" in capsys.readouterr().err
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    assert auv_log(["info", str(tmp_path / "junk.mcap")]) == 2


def test_auv_sim_writes_run_mcap_unless_told_not_to(tmp_path):
    from autopilot.sim.cli import main as auv_sim

    base = ["run", "--scenario", "line", "--duration", "3", "--plant", "python", "--no-plot"]
    assert auv_sim([*base, "--out", str(tmp_path / "a")]) == 0
    summary, msgs = _messages(tmp_path / "a" / "run.mcap")
    assert {ch.topic for ch in summary.channels.values()} >= {"/plant/state", "/reference", "/wrench/demanded"}
    assert sum(1 for topic, _, _ in msgs if topic == "/plant/state") == 300
    assert auv_sim([*base, "--no-mcap", "--out", str(tmp_path / "b")]) == 0
    assert not (tmp_path / "b" / "run.mcap").exists()
