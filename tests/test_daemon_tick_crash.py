"""An autopilot must not die from what it computes (issue 20, defect 1).

The crash that was seen: in HOLD a nav feed crossed a 50 m circular fence at 2.5 m/s, the fence
failsafe started RETURN, and with the nav sample then repeated unchanged at 60 m the dead reckoning
(the model carried forward under the forces sent) went through 90 degrees of pitch and raised
``ValueError: math domain error`` in the model about 6 s later: the daemon exited with code 1. Here
that sequence is flown on the pilot and on the real daemon process, and an exception is injected into
the real daemon's tick: it stays up, in a defined failsafe, serving MAVLink, its state files whole.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import pytest
import yaml

from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import GroundInputs, Mode, Pilot, Request
from autopilot.links.can.hub import start_hub_process
from autopilot.links.mavlink import storage
from autopilot.links.mavlink.vehicle import VehicleMode
from autopilot.sim.sil import free_udp_port
from mission import model as mm
from mission.client import MissionClient
from tests.daemon_support import LockstepNav, ground_station, start_daemon

CFG = load_config()
DT = 1.0 / CFG.loop.rate_hz
FENCE = mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, mm.MAV_FRAME_LOCAL_NED, 50.0)],
                      mm.MISSION_TYPE_FENCE)
CROSS_TICKS = 800  # 40 m -> 60 m at 2.5 m/s


def crossing(k: int) -> tuple[float, ...]:
    """North 40 m -> 60 m at 2.5 m/s at 5 m depth, then the same sample, unchanged, at 60 m."""
    if k < CROSS_TICKS:
        return (40.0 + 2.5 * k * DT, 0.0, 5.0, 0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0)
    return (60.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_the_fence_return_sequence_with_a_repeated_sample_keeps_the_pilot_ticking():
    pilot = Pilot(CFG)
    pilot.set_fence(FENCE)
    modes = []
    for k in range(CROSS_TICKS + 1500):  # 15 s of the repeated sample (it raised after about 6)
        out = pilot.tick(k * DT, crossing(k), 0.0, GroundInputs(), [Request("arm")] if k == 0 else ())
        modes.append(out.mode)
    assert Mode.RETURN in modes and out.failsafe == "fence" and out.mode == Mode.RETURN
    assert all(math.isfinite(v) for v in pilot._last_state)  # the prediction held, it did not blow up
    assert abs(pilot._last_state[3]) < math.pi / 2


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


def lockstep_daemon(tmp_path, hub, port, extra=None):
    return start_daemon(tmp_path, hub, port, {"loop": {"clock": "lockstep"}} | (extra or {}))


def arm(url, nav, state_at):
    """Arm over MAVLink while the lock-step nav runs (the daemon ticks only on nav)."""
    with MissionClient(url, connect_timeout_s=20.0) as mc:
        for _ in range(100):
            nav.fly(5, state_at)
            try:
                mc.arm(True)
                return
            except Exception:  # noqa: BLE001 - no nav sample in yet: refused, try again
                continue
        raise AssertionError("the daemon never armed")


def heartbeat(gcs):
    """The daemon's next HEARTBEAT (the lock-step nav is paused: MAVLink runs on its own threads);
    the ones queued while the test flew are old."""
    while gcs.recv_match(blocking=False) is not None:
        pass
    gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
    m = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert m is not None, "no HEARTBEAT: MAVLink is not alive"
    return m


@pytest.mark.timeout(180)
def test_the_daemon_flies_the_fence_return_sequence_without_dying(tmp_path, hub):
    port = free_udp_port()
    proc = lockstep_daemon(tmp_path, hub, port)
    nav = LockstepNav(hub.bus_config())
    try:
        url = f"udpout:127.0.0.1:{port}"
        gcs = ground_station(port)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            mc.upload(FENCE)
        arm(url, nav, lambda k: crossing(0))
        k0 = nav.tick
        nav.fly(CROSS_TICKS + 1200, lambda k: crossing(k - k0))  # the old daemon died ~600 ticks into the repeat
        assert proc.poll() is None
        hb = heartbeat(gcs)
        assert hb.custom_mode == VehicleMode.RETURN.custom_mode  # the fence failsafe
        assert nav.commands[-1].enable
    finally:
        nav.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out[-3000:]
    assert "Traceback" not in out
    assert storage.load_mission_list(tmp_path / "state", mm.MISSION_TYPE_FENCE).same(FENCE.normalized())


# Started in place of auv-autopilot: the real daemon, with its Pilot.tick made to raise from the
# 200th tick after arming on (an injected exception: a failure we cannot cause for real on demand).
INJECT = """
import sys
from autopilot.daemon import cli, pilot

real_tick, armed_ticks = pilot.Pilot.tick, [0]

def tick(self, *args, **kwargs):
    if self.armed:
        armed_ticks[0] += 1
        if armed_ticks[0] > 200:
            raise ZeroDivisionError("injected")
    return real_tick(self, *args, **kwargs)

pilot.Pilot.tick = tick
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.timeout(180)
def test_an_exception_in_the_tick_gives_a_failsafe_and_the_daemon_lives_on(tmp_path, hub):
    port = free_udp_port()
    cfg = {"mavlink": {"connect": f"udpin:127.0.0.1:{port}"}, "can": hub.bus_config() | {"log": None},
           "state_dir": str(tmp_path / "state"), "loop": {"clock": "lockstep"}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    proc = subprocess.Popen([sys.executable, "-c", INJECT, "--config", str(tmp_path / "c.yaml")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    nav = LockstepNav(hub.bus_config())
    level = lambda k: (10.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)  # noqa: E731
    try:
        url = f"udpout:127.0.0.1:{port}"
        gcs = ground_station(port)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            mc.upload(mm.mission_of([mm.waypoint(30, 0, 5)]))
            mc.set_param("GUI_LOOKAHEAD", 7.5)
        arm(url, nav, level)
        nav.fly(800, level)  # 200 good ticks, then 600 that raise
        assert proc.poll() is None
        texts = []
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not any("CRASH" in t.text for t in texts):
            m = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if m is not None:
                texts.append(m)
        crash = [t for t in texts if "CRASH" in t.text]
        assert crash and crash[0].severity == 2, [t.text for t in texts]  # MAV_SEVERITY_CRITICAL
        hb = heartbeat(gcs)
        assert hb.system_status == 5 and hb.base_mode & 128  # MAV_STATE_CRITICAL, still armed
        # the blind ascent (failsafe.nav_lost: ascend) drives the actuators: nose-up, slow
        assert nav.commands[-1].enable and any(nav.commands[-1].thrusts)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            assert mc.get_param("GUI_LOOKAHEAD") == 7.5  # MAVLink serves as before
    finally:
        nav.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out[-3000:]
    assert out.count("Traceback") == 1 and "ZeroDivisionError: injected" in out  # logged once
    state = tmp_path / "state"
    assert json.loads((state / "params.json").read_text())["values"]["GUI_LOOKAHEAD"] == 7.5
    assert (state / "mission.json").exists() and json.loads((state / "mission.json").read_text())

