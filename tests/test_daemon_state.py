"""State files of the daemon: a damaged file is kept aside and reported, never silently dropped."""

import json
import os
import signal
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from autopilot.links.can.hub import start_hub_process  # noqa: E402
from autopilot.links.mavlink import storage  # noqa: E402
from autopilot.parameters import ParameterStore  # noqa: E402
from autopilot.sim.sil import free_udp_port  # noqa: E402
from tests.daemon_support import start_daemon as _daemon  # noqa: E402
from mission import model as mm  # noqa: E402


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


def _statustexts_after_connect(port, seconds=4.0):
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    texts, hb, end = [], None, time.monotonic() + seconds
    while time.monotonic() < end:
        c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        m = c.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.3)
        if m is not None and m.get_type() == "STATUSTEXT":
            texts.append((m.severity, m.text))
        elif m is not None:
            hb = m
    c.close()
    return hb, texts


def test_truncated_mission_and_params_are_kept_aside_and_reported(tmp_path, hub):
    state = tmp_path / "state"
    state.mkdir()
    (state / "mission.json").write_text('{"mission_type": 0, "items": [{"command": 16, "fra')  # cut mid-write
    (state / "params.json").write_bytes(b"\xff\xfe not json")
    port = free_udp_port()
    proc = _daemon(tmp_path, hub, port)
    try:
        hb, texts = _statustexts_after_connect(port)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    assert hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    # the damaged files are renamed aside, not deleted, not overwritten
    aside = sorted(p.name for p in state.glob("*.corrupt-*"))
    assert len(aside) == 2 and aside[0].startswith("mission.json.corrupt-") and aside[1].startswith(
        "params.json.corrupt-"), aside
    assert (state / aside[0]).read_text().startswith('{"mission_type": 0')
    # the log says so, naming the file
    assert "mission.json" in out and "corrupt" in out.lower(), out
    assert "params.json" in out, out
    # and a ground station that connects later is told, at a severity that is not ignored
    critical = [t for sev, t in texts if sev <= mavutil.mavlink.MAV_SEVERITY_ERROR]
    assert any("mission.json" in t for t in critical), texts
    assert any("params.json" in t for t in critical), texts


def test_read_json_moves_a_damaged_file_aside(tmp_path):
    p = tmp_path / "x.json"
    assert storage.read_json(p) is None  # missing is not damage
    storage.write_json(p, {"a": 1})
    assert storage.read_json(p) == {"a": 1}
    p.write_text("")
    with pytest.raises(storage.CorruptStateFile) as e:
        storage.read_json(p)
    assert "empty" in e.value.reason and not p.exists() and e.value.moved_to.exists()
    assert len(e.value.short()) <= 50


def test_wrong_content_in_valid_json_is_moved_aside(tmp_path):
    storage.write_json(tmp_path / "fence.json", mm.Mission((), 0).to_json())  # a mission in the fence file
    with pytest.raises(storage.CorruptStateFile):
        storage.load_mission_list(tmp_path, 1)
    assert list(tmp_path.glob("fence.json.corrupt-*"))
    assert storage.load_mission_list(tmp_path, 1).items == ()  # now simply absent


def test_params_json_with_a_wrong_shape_is_kept_aside(tmp_path):
    (tmp_path / "params.json").write_text(json.dumps({"format": "auv-params/1", "values": [1, 2]}))
    s = ParameterStore(tmp_path)
    assert s.corrupt is not None and "params.json" in str(s.corrupt)
    assert list(tmp_path.glob("params.json.corrupt-*"))
