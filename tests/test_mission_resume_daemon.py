"""Resume after kill -9 of the real daemon mid-mission (issue 12 part 3), and what a ground station
sees meanwhile: MISSION_ITEM_REACHED for each item, MISSION_CURRENT with its MAVLink 2 extensions.

The daemon runs as a process on its wall clock, on a loopback CAN hub, MAVLink over UDP. The nav
source is this test: it puts the vehicle on the item MISSION_CURRENT names (a vehicle that flies
each leg in no time), so the test is about the mission bookkeeping across a crash, not about
guidance. The mission loops once with DO_JUMP; the daemon is killed in the second pass, restarted
on the same state directory and resumed with ``auv-mission start --resume``: it flies on from the
persisted item with the persisted jump counter (the loop is not flown a third time).
"""

import json
import os
import subprocess
import threading
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from autopilot.links.can.hub import start_hub_process  # noqa: E402
from autopilot.links.can.vehicle import CanNavPublisher  # noqa: E402
from autopilot.sim.sil import free_udp_port, mission_command  # noqa: E402
from mission import model as mm  # noqa: E402
from mission.client import MissionClient, MissionError  # noqa: E402
from tests.daemon_support import ground_station as ground  # noqa: E402
from tests.daemon_support import start_daemon  # noqa: E402

M = mavutil.mavlink
MISSION = mm.mission_of([mm.waypoint(30, 0, 5), mm.waypoint(30, 30, 5), mm.waypoint(0, 30, 5),
                         mm.MissionItem(mm.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, 0, 1),
                         mm.waypoint(-20, 0, 5)])
POINTS = {i: (it.x, it.y, it.z) for i, it in enumerate(MISSION.items) if it.command == mm.CMD_NAV_WAYPOINT}


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


class TeleportNav:
    """Publishes the nav state at 20 Hz: the vehicle at ``self.position``, level, moving at 1 m/s."""

    def __init__(self, bus_config):
        self.pub = CanNavPublisher(bus_config)
        self.position = (0.0, 0.0, 5.0)
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        k = 0
        while not self._stop.is_set():
            n, e, d = self.position
            self.pub.send_nav(k, time.monotonic() - self._t0, (n, e, d, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
            self.pub.poll()
            k += 1
            self._stop.wait(0.05)

    def close(self):
        self._stop.set()
        self._thread.join(2)
        self.pub.close()


def arm_once_nav_is_in(mc, timeout_s=20.0):
    """Arm as an operator does: the vehicle refuses (TEMPORARILY_REJECTED) until its first valid nav
    sample is in, which a loaded machine can delay past the first heartbeat."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return mc.arm(True)
        except MissionError as exc:
            if exc.result != M.MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def fly(c, nav, until, timeout_s=60.0):
    """Follow MISSION_CURRENT with the teleporting nav; returns (reached seqs, MISSION_CURRENTs) once
    ``until(reached, currents)`` holds."""
    reached, currents = [], []
    deadline, last_hb = time.monotonic() + timeout_s, 0.0
    while time.monotonic() < deadline:
        if time.monotonic() - last_hb > 0.5:
            c.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last_hb = time.monotonic()
        m = c.recv_match(type=["MISSION_CURRENT", "MISSION_ITEM_REACHED"], blocking=True, timeout=0.2)
        if m is None:
            continue
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        else:
            currents.append(m)
            if m.mission_state == M.MISSION_STATE_ACTIVE and m.seq in POINTS:
                nav.position = POINTS[m.seq]
        if until(reached, currents):
            return reached, currents
    raise AssertionError(f"timed out: reached {reached}, last current "
                         f"{currents[-1].seq if currents else None}")


@pytest.mark.timeout(300)
def test_kill_9_mid_mission_then_resume_flies_on_from_the_persisted_item(tmp_path, hub):
    port = free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    nav = TeleportNav(hub.bus_config())
    proc = start_daemon(tmp_path, hub, port)
    try:
        c = ground(port)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            mc.upload(MISSION)
            arm_once_nav_is_in(mc)
            mc.start(0)
        # first pass, the jump, and the second pass's first item: then kill -9
        reached, currents = fly(c, nav, lambda r, _c: r[-4:] == [0, 1, 2, 0])
        assert reached == [0, 1, 2, 0]  # REACHED for every navigation item, none for DO_JUMP
        active = [m for m in currents if m.mission_state == M.MISSION_STATE_ACTIVE]
        assert active and all(m.total == len(MISSION) and m.mission_mode == 1 for m in active)
        time.sleep(0.3)  # the progress is written on the MAVLink timer thread (within 10 ms)
        proc.kill()
        proc.communicate(timeout=20)
        c.close()
        progress = json.loads((tmp_path / "state" / "progress.json").read_text())
        assert progress["seq"] == 1 and progress["jumps"] == [[3, 1]] and progress["state"] == "active"

        proc = start_daemon(tmp_path, hub, port)
        c = ground(port)
        m = c.recv_match(type="MISSION_CURRENT", blocking=True, timeout=5)
        assert (m.seq, m.total, m.mission_state, m.mission_mode) == (1, 5, M.MISSION_STATE_PAUSED, 2)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            arm_once_nav_is_in(mc)  # so the CLI's own --arm below is not refused for want of nav
        out = subprocess.run(mission_command() + ["start", "--arm", "--resume", "--connect", url],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "resumed at item 1" in out.stdout
        reached, currents = fly(c, nav, lambda r, cur: cur[-1].mission_state == M.MISSION_STATE_COMPLETE)
        assert reached == [1, 2, 4]  # on from item 1; the jump already made once is not made again
        assert currents[-1].seq == 4 and currents[-1].total == 5
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            assert mc.download().same(MISSION.normalized())
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=20)
        nav.close()
