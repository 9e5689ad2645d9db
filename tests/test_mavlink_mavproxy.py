"""MAVProxy (a real third-party ground station) against the running vehicle server.

MAVProxy is driven through its stdin (a pipe, so it reads commands line by line) and we wait for its
output lines; a second test uses the headless ``--non-interactive --cmd`` path over TCP. Note:
MAVProxy scales x/y of every item by 1e7 (lat/lon), so missions for it use a global frame.
"""

from __future__ import annotations

import json
from dataclasses import replace
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from autopilot.parameters import PARAMETERS
from mission import formats
from mission import model as mm
from tests.mavlink_fixtures import ServerProcess, read_state_mission

from tests.ci_required import MAVPROXY, needs_mavproxy, require_mavproxy

pytestmark = needs_mavproxy
ORIGIN = mm.Origin(43.0, 5.0, 0.0)


def global_box() -> mm.Mission:
    """The box example in GLOBAL_RELATIVE_ALT, lat/lon on a 1e-6 degree grid (MAVProxy saves %f)."""
    items = []
    for it in formats.load(Path(mm.__file__).parent / "examples" / "box.yaml").items:
        if it.command == mm.CMD_NAV_WAYPOINT:
            lat, lon = ORIGIN.to_latlon(it.x, it.y)
            it = mm.MissionItem(16, mm.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, it.param2, 0, 0, round(lat, 6),
                                round(lon, 6), -it.z)
        items.append(it)
    return mm.Mission(tuple(items))


def near(a: mm.Mission, b: mm.Mission, tol_deg: float = 2e-7) -> bool:
    """Equal except for lat/lon within ``tol_deg``: MAVProxy truncates lat*1e7 to an integer where the
    spec'd conversion rounds (a 1e-7 degree, 1 cm difference)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a.items, b.items):
        if abs(x.x - y.x) > tol_deg or abs(x.y - y.y) > tol_deg:
            return False
        if not replace(x, x=0.0, y=0.0).same(replace(y, x=0.0, y=0.0)):
            return False
    return True


class MavProxy:
    def __init__(self, url: str, cwd: Path, extra: list[str] = (), stdin=subprocess.PIPE):
        require_mavproxy()
        self.lines: "queue.Queue[str]" = queue.Queue()
        self.log: list[str] = []
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master={url}", "--target-system=1", "--target-component=1",
             *extra], stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=str(cwd))
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, cmd: str) -> None:
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()

    def expect(self, fragment: str, timeout: float = 10.0, seen: bool = False) -> str:
        """Wait for an output line containing ``fragment`` (``seen``: an earlier line counts too)."""
        if seen:
            for line in self.log:
                if fragment in line:
                    return line
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            self.log.append(line)
            if fragment in line:
                return line
        raise AssertionError(f"MAVProxy never printed {fragment!r}; last lines:\n" + "\n".join(self.log[-25:]))

    def close(self) -> None:
        if self.proc.stdin:
            try:
                self.proc.stdin.close()  # MAVProxy stops at end of input (and exits 1 even when clean)
            except OSError:
                pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


@pytest.mark.parametrize("transport", ["udpin", "tcpin"])
def test_mavproxy_upload_download_param_arm_start(tmp_path, transport):
    mission = global_box()
    formats.save(mission, tmp_path / "box.txt")
    deep = mm.Mission(mission.items[:2] + (mm.MissionItem(16, 3, 0, 4, 0, 0, 43.0001, 5.0001, -500.0),))
    formats.save(deep, tmp_path / "deep.txt")
    with ServerProcess(tmp_path / "state", transport=transport, extra=["--origin", "43,5,0"]) as srv:
        mp = MavProxy(srv.url, tmp_path)
        try:
            mp.expect("Detected vehicle 1:1", 15)
            mp.send("wp load box.txt")
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            assert near(read_state_mission(srv.state_dir), mission.normalized())
            # a mission with an item below the depth limit is refused; the previous one stays
            mp.send("wp load deep.txt")
            mp.expect("INVALID_PARAM7")
            assert near(read_state_mission(srv.state_dir), mission.normalized())
            # download back
            mp.send("wp save back.txt")
            mp.expect(f"Saved {len(mission)} waypoints to back.txt")
            assert near(formats.load(tmp_path / "back.txt"), mission.normalized())
            # parameter: set, read back, refused out of range (once MAVProxy has fetched the list)
            mp.expect(f"Received {len(PARAMETERS)} parameters", 15, seen=True)
            mp.send("param set CTL_D0 1.25")
            shown = None
            for _ in range(20):  # MAVProxy shows its cache, updated by the vehicle's PARAM_VALUE
                time.sleep(0.2)
                mp.send("param show CTL_D0")
                shown = float(mp.expect("CTL_D0 ").split()[-1])
                if shown == pytest.approx(1.25):
                    break
            assert shown == pytest.approx(1.25)
            mp.send("param set CTL_D0 1000")
            mp.expect("Failed to set CTL_D0")
            stored = json.loads((srv.state_dir / "params.json").read_text())["values"]
            assert stored["CTL_D0"] == pytest.approx(1.25)
            # arm and start the mission
            mp.send("arm throttle")
            mp.expect("COMPONENT_ARM_DISARM: ACCEPTED")
            mp.send("long MISSION_START 0 0")
            mp.expect("MISSION_START: ACCEPTED")
            mp.send("wp load box.txt")  # now running: DENIED
            mp.expect("TYPE_MISSION: DENIED")
        finally:
            mp.close()
        assert srv.alive()


def test_mavproxy_headless_cmd_upload_over_tcp(tmp_path):
    mission = global_box()
    formats.save(mission, tmp_path / "box.txt")
    with ServerProcess(tmp_path / "state", transport="tcpin", extra=["--origin", "43,5,0"]) as srv:
        mp = MavProxy(srv.url, tmp_path, extra=["--non-interactive", "--cmd=wp load box.txt"],
                      stdin=subprocess.DEVNULL)
        try:
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 20)
        finally:
            mp.proc.terminate()
            mp.close()
        assert near(read_state_mission(srv.state_dir), mission.normalized())


def test_mavproxy_local_ned_is_refused_with_a_hint_and_float_items_work(tmp_path):
    """Issue 14, defect 9: MAVProxy sends MISSION_ITEM_INT x/y as lat/lon x 1e7 in every frame, so a
    LOCAL_NED leg of 80 m arrives as 80 km (the spec's 1e4). Nothing in the packet tells the two apart,
    so such a mission is refused with a STATUSTEXT that says to use a global frame; MAVProxy's float
    items (``set wp_use_mission_int 0``) carry metres and are flown as planned."""
    local = mm.Mission((mm.waypoint(80.0, 0.0, 5.0), mm.waypoint(80.0, 40.0, 5.0)))
    formats.save(local, tmp_path / "local.txt")
    with ServerProcess(tmp_path / "state", extra=["--origin", "43,5,0"]) as srv:
        mp = MavProxy(srv.url, tmp_path)
        try:
            mp.expect("Detected vehicle 1:1", 15)
            mp.send("wp load local.txt")
            mp.expect("INVALID_PARAM5_X")
            mp.expect("use a global frame", seen=True)
            assert len(read_state_mission(srv.state_dir)) == 0
            mp.send("set wp_use_mission_int 0")
            mp.send("wp load local.txt")
            mp.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            stored = read_state_mission(srv.state_dir)
            assert [(it.frame, it.x, it.y) for it in stored.items] == [(mm.MAV_FRAME_LOCAL_NED, 80.0, 0.0),
                                                                        (mm.MAV_FRAME_LOCAL_NED, 80.0, 40.0)]
        finally:
            mp.close()
