"""The daemon's live MCAP log: written beside the flight log while it flies, read back with the mcap reader."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from autopilot.core.controller import true_parameter_vectors
from autopilot.daemon.config import load_config
from autopilot.logs.mcap_live import LiveMcap, mcap_log_path, read_unfinished

TOPICS = {"/daemon/nav", "/daemon/reference", "/daemon/wrench", "/daemon/actuators", "/daemon/estimates",
          "/daemon/mode", "/daemon/loop", "/events"}


NOMINAL = load_config().vehicle
HATS = [[f * t for f, t in zip((0.5, 2.0, *[1.0] * 20), vec)] for vec in true_parameter_vectors(NOMINAL)]


def _sample(i: int, mode: str = "MISSION") -> tuple:
    """A tick's hand-over as the daemon builds it (see SAMPLE_FIELDS)."""
    state = tuple(0.1 * i + k for k in range(10))
    return (0.01 * i, i, mode, True, None, 0, state, state, (1.0, 2.0, 3.0), (10.0, 11.0, 12.0),
            (0.1, 0.2, 0.3, 0.4), (NOMINAL, *HATS), (), 1e-4, 2e-5, 1e-6, 0)


@pytest.fixture(scope="module")
def sil_run(tmp_path_factory):
    from autopilot.sim.sil import run_sil

    out = tmp_path_factory.mktemp("live")
    run_sil(scenario="line", out=out, duration=3.0, plot=False,
            daemon_args=("--stats-out", str(out / "stats.json")),
            overrides={"logging.mcap": str(out / "daemon.mcap")})
    return out


def test_the_daemon_writes_every_channel_once_per_tick_in_time_order(sil_run):
    with open(sil_run / "daemon.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()   # the SIGTERM path finished the file: summary and index present
        msgs = [(ch.topic, m.log_time, json.loads(m.data)) for _, ch, m in reader.iter_messages(log_time_order=False)]
    assert {ch.topic for ch in summary.channels.values()} == TOPICS
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert schema.encoding == "jsonschema" and ch.message_encoding == "json"
        props = json.loads(schema.data)["properties"]
        for _, _, data in (m for m in msgs if m[0] == ch.topic):
            assert set(data) <= set(props)   # every field a message carries is in its schema

    times = [t for _, t, _ in msgs]
    assert times == sorted(times)            # written in time order, as the ticks came
    by_topic: dict[str, list[dict]] = {}
    for topic, _, data in msgs:
        by_topic.setdefault(topic, []).append(data)

    with open(sil_run / "flight_log.csv") as fh:
        rows = list(csv.DictReader(fh))      # written by the same tick: one row per tick
    stats = json.loads((sil_run / "stats.json").read_text())
    assert stats["ticks"] == len(rows) > 200
    for topic in ("/daemon/nav", "/daemon/wrench", "/daemon/actuators", "/daemon/loop"):
        assert len(by_topic[topic]) == len(rows), topic
    assert len(by_topic["/daemon/reference"]) == sum(1 for r in rows if r["x_d"]) > 100
    assert len(by_topic["/daemon/estimates"]) == sum(1 for r in rows if r["estimate_ratio_min"])
    assert [m["tick"] for m in by_topic["/daemon/wrench"]] == [int(r["tick"]) for r in rows]
    last = rows[-1]
    assert by_topic["/daemon/wrench"][-1]["tau_u"] == pytest.approx(float(last["tau_u"]))
    assert by_topic["/daemon/reference"][-1]["x_d"] == pytest.approx(float(last["x_d"]))
    assert by_topic["/daemon/estimates"][-1]["estimate_ratio_max"] == pytest.approx(float(last["estimate_ratio_max"]))
    assert by_topic["/daemon/estimates"][-1]["estimate_ratio_min"] == pytest.approx(float(last["estimate_ratio_min"]))
    assert [m["mode"] for m in by_topic["/daemon/mode"]][-1] == last["mode"]
    assert len(by_topic["/events"]) >= 1     # at least the arming / mode start transition
    actuators = {ch.topic: json.loads(summary.schemas[ch.schema_id].data)["properties"]
                 for ch in summary.channels.values()}["/daemon/actuators"]
    assert set(by_topic["/daemon/actuators"][-1]) == set(actuators) >= {"thrust_0"}   # every command, every tick

    assert stats["mcap_dropped"] == 0
    assert 0 < stats["mcap_enqueue_us_median"] <= 20.0   # the budget for the hand-over


def test_the_hand_over_costs_microseconds_while_the_writer_runs(tmp_path):
    log = LiveMcap(tmp_path / "bench.mcap", 3, 4, 0)
    costs = []
    for i in range(5000):
        s = _sample(i)
        start = time.perf_counter()
        log.put(s)
        costs.append(time.perf_counter() - start)
        if i % 100 == 0:
            time.sleep(0.002)                 # let the writer thread run between bursts, as ticks do
    counts = log.close()
    costs.sort()
    assert costs[len(costs) // 2] < 20e-6
    assert counts["/daemon/wrench"] == 5000 and log.dropped == 0


def test_a_full_queue_drops_and_counts_instead_of_waiting(tmp_path):
    log = LiveMcap(tmp_path / "full.mcap", 3, 4, 0, capacity=5)
    taken = [log.put(_sample(i)) for i in range(50)]   # faster than the writer's first drain (50 ms)
    counts = log.close()
    assert log.dropped == taken.count(False) > 0
    assert counts["/daemon/wrench"] == taken.count(True)


def test_mode_is_logged_on_change_only_and_estimates_as_ratios(tmp_path):
    log = LiveMcap(tmp_path / "mode.mcap", 3, 4, 0)
    for i, mode in enumerate(["IDLE", "IDLE", "MISSION", "MISSION", "HOLD"]):
        log.put(_sample(i, mode))
    assert log.close()["/daemon/mode"] == 3
    with open(tmp_path / "mode.mcap", "rb") as fh:
        est = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/daemon/estimates"])]
    assert len(est) == 5
    assert est[0]["estimate_ratio_min"] == pytest.approx(0.5) and est[0]["estimate_ratio_max"] == pytest.approx(2.0)


CRASH = """
import os, signal, sys, time
sys.path.insert(0, {root!r})
from tests.test_log_live import _sample
from autopilot.logs.mcap_live import LiveMcap
log = LiveMcap({path!r}, 3, 4, 0, chunk_size=4096)
for i in range(2000):
    log.put(_sample(i))
time.sleep(0.5)                                   # the writer drains: complete chunks reach the file
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_killed_writer_leaves_the_written_chunks_readable(tmp_path):
    path = tmp_path / "crash.mcap"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = subprocess.run([sys.executable, "-c", CRASH.format(root=root, path=str(path))], timeout=60)
    assert p.returncode == -signal.SIGKILL
    with open(path, "rb") as fh, pytest.raises(McapError):
        make_reader(fh).get_summary()           # no footer / summary: the indexed reader refuses it
    msgs = list(read_unfinished(path))
    ticks = [m["tick"] for topic, _, m in msgs if topic == "/daemon/wrench"]
    assert 1000 < len(ticks) < 2000             # all but the open chunk
    assert ticks == list(range(len(ticks)))     # a prefix of the run, in order


def test_auto_names_one_file_per_start_in_the_state_logs(tmp_path):
    path = mcap_log_path("auto", tmp_path)
    assert path.parent == tmp_path / "logs" and path.parent.is_dir()
    assert path.name.startswith("flight-") and path.suffix == ".mcap"
    assert mcap_log_path(None, tmp_path) is None
    assert mcap_log_path("x.mcap", tmp_path).name == "x.mcap"


def test_logging_mcap_config_key(tmp_path):
    from autopilot.core.params import ConfigError

    assert load_config().mcap_log == "auto"                      # the shipped default: a log every run
    assert load_config(None, {"logging.mcap": "/tmp/f.mcap"}).mcap_log == "/tmp/f.mcap"
    cfg = tmp_path / "c.yaml"
    cfg.write_text("logging:\n  mcap: null\n")
    assert load_config(cfg).mcap_log is None
    for bad in ("logging:\n  mcap: 3\n", "logging:\n  csv: auto\n"):
        cfg.write_text(bad)
        with pytest.raises(ConfigError, match="logging"):
            load_config(cfg)


def test_an_unwritable_log_path_is_a_configuration_error(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"logging:\n  mcap: {tmp_path / 'missing' / 'x.mcap'}\ncan:\n  interface: virtual\n"
                   f"mavlink:\n  connect: udpin:127.0.0.1:0\nstate_dir: {tmp_path / 'state'}\n")
    p = subprocess.run([sys.executable, "-m", "autopilot", "--config", str(cfg)], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2, p.stderr              # not 3, "cannot open a link"
    assert "logging.mcap" in p.stderr and "x.mcap" in p.stderr
