"""``auv-mission`` against a running server process: upload, download, clear, start, validate."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mission import formats
from mission import model as mm
from tests.mavlink_fixtures import ServerProcess, read_state_mission

EXAMPLE = Path(mm.__file__).parent / "examples" / "box.yaml"


def tool(*args, timeout=30):
    exe = shutil.which("auv-mission", path=str(Path(sys.executable).parent))
    cmd = [exe] if exe else [sys.executable, "-m", "mission.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with ServerProcess(tmp_path_factory.mktemp("cli_state"), extra=["--origin", "43,5,0"]) as s:
        yield s


def test_validate_example_ok():
    r = tool("validate", str(EXAMPLE))
    assert r.returncode == 0, r.stderr
    m = formats.load(EXAMPLE)
    n_wp = len(mm.to_waypoints(m, mm.Origin(), 1.5, 4.0))
    assert "OK" in r.stdout and f"{len(m)} items, {n_wp} waypoints" in r.stdout


def test_validate_bad_file(tmp_path):
    f = tmp_path / "deep.yaml"
    f.write_text("items:\n  - waypoint: {north: 1, east: 2, depth: 150}\n  - raw: {command: 177, frame: 2}\n")
    r = tool("validate", str(f))
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("auv-mission: error:") and "INVALID_PARAM7" in last
    r = tool("validate", str(tmp_path / "missing.yaml"))
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("fmt", ["yaml", "txt", "plan"])
def test_upload_download_round_trip(server, tmp_path, fmt):
    src = tmp_path / f"box.{fmt}"
    formats.save(formats.load(EXAMPLE), src)
    r = tool("upload", str(src), "--connect", server.url)
    assert r.returncode == 0, r.stderr
    assert f"uploaded {len(formats.load(EXAMPLE))} items" in r.stdout and "uploading" in r.stderr
    out = tmp_path / f"back.{fmt}"
    r = tool("download", "-o", str(out), "--connect", server.url)
    assert r.returncode == 0, r.stderr
    assert formats.load(out).same(formats.load(EXAMPLE).normalized())
    r = tool("download", "--connect", server.url, "-q")
    assert formats.parse_yaml(r.stdout).same(formats.load(EXAMPLE).normalized())


def test_refused_upload_fails_with_reason_and_keeps_mission(server, tmp_path):
    assert tool("upload", str(EXAMPLE), "--connect", server.url).returncode == 0
    f = tmp_path / "bad.yaml"
    f.write_text("items:\n  - waypoint: {north: 1, east: 2, depth: 5}\n  - waypoint: {north: 1, east: 2, depth: 500}\n")
    r = tool("upload", str(f), "--connect", server.url)
    assert r.returncode == 1
    assert "INVALID_PARAM7" in r.stderr.strip().splitlines()[-1]
    assert read_state_mission(server.state_dir).same(formats.load(EXAMPLE).normalized())


def test_start_clear_and_no_vehicle(server, tmp_path):
    assert tool("upload", str(EXAMPLE), "--connect", server.url).returncode == 0
    r = tool("start", "--connect", server.url)  # not armed
    assert r.returncode == 1 and "DENIED" in r.stderr
    r = tool("start", "--arm", "--connect", server.url)
    assert r.returncode == 0, r.stderr
    r = tool("clear", "--connect", server.url)  # running: refused
    assert r.returncode == 1 and "DENIED" in r.stderr
    from mission.client import MissionClient
    with MissionClient(server.url, timeout_s=0.5) as c:
        c.arm(False)
    r = tool("clear", "--connect", server.url)
    assert r.returncode == 0, r.stderr
    assert len(read_state_mission(server.state_dir)) == 0
    from tests.mavlink_fixtures import free_port
    r = tool("download", "--connect", f"udpout:127.0.0.1:{free_port()}", "--timeout", "0.3")
    assert r.returncode == 1 and "no heartbeat" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_full_flow_upload_download_param_arm_start(server, tmp_path):
    """The same as with MAVProxy and MAVSDK: upload, download identical, set a parameter, arm, start."""
    assert tool("upload", str(EXAMPLE), "--connect", server.url).returncode == 0
    out = tmp_path / "back.yaml"
    assert tool("download", "-o", str(out), "--connect", server.url).returncode == 0
    assert formats.load(out).same(formats.load(EXAMPLE).normalized())
    r = tool("param", "GUI_LOOKAHEAD", "11", "--connect", server.url)
    assert r.returncode == 0 and "GUI_LOOKAHEAD = 11" in r.stdout, r.stderr
    r = tool("param", "GUI_LOOKAHEAD", "-3", "--connect", server.url, "--retries", "1")
    assert r.returncode == 1 and "kept 11" in r.stderr
    r = tool("param", "GUI_LOOKAHEAD", "--connect", server.url)
    assert r.returncode == 0 and "GUI_LOOKAHEAD = 11" in r.stdout
    assert tool("arm", "--connect", server.url).returncode == 0
    r = tool("start", "--first", "1", "--connect", server.url)
    assert r.returncode == 0 and "started at item 1" in r.stdout, r.stderr
    assert tool("disarm", "--connect", server.url).returncode == 0


def test_validate_uses_the_files_origin(tmp_path):
    o = mm.Origin(43.0, 5.0)
    lat, lon = o.to_latlon(40.0, 30.0)
    m = mm.Mission((mm.MissionItem(16, 6, 0, 4, 0, float("nan"), lat, lon, -8.0),))
    formats.save(m, tmp_path / "g.plan", origin=o)
    r = tool("validate", str(tmp_path / "g.plan"))
    assert r.returncode == 0 and "deepest 8.0 m" in r.stdout, r.stderr
    # against an origin far away the point is out of range
    r = tool("validate", str(tmp_path / "g.plan"), "--origin", "0,0")
    assert r.returncode == 1 and "INVALID_PARAM5_X" in r.stderr
