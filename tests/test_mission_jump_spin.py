"""A DO_JUMP loop over a waypoint already reached (issue 20, defect 5): the mission was a waypoint plus
DO_JUMP(0, forever) with the vehicle on the waypoint, and it spun inside a tick (138 reach/jump
cycles in 0.67 s, up to 6 per tick, ticks up to 224 ms, 138 MISSION_ITEM_REACHED, then the overrun
failsafe). Now at most one item completes per tick and MISSION_ITEM_REACHED is rate limited. The
real daemon in lock step, the nav on the waypoint, a pymavlink ground station."""

from __future__ import annotations

import re
import time

import pytest

from autopilot.links.can.hub import start_hub_process
from autopilot.links.mavlink.peers import (DAEMON_TEXT_BURST, DAEMON_TEXT_RATE_PER_S, REACHED_BURST,
                                          REACHED_RATE_PER_S)
from autopilot.sim.sil import free_udp_port
from mission import executor as mex
from mission import model as mm
from mission.client import MissionClient
from tests.daemon_support import LockstepNav, ground_station, start_daemon

LOOP = mm.mission_of([mm.waypoint(10, 0, 5), mm.MissionItem(mm.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, 0, -1)])
ON_THE_POINT = (10.0, 0.0, 5.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0)
TICKS = 300


def test_the_executor_completes_at_most_one_item_per_tick():
    limits = mm.MissionLimits()
    plan = mex.compile_plan(LOOP, limits, 1.0, mm.Mission((), mm.MISSION_TYPE_RALLY))
    ex = mex.MissionExecutor(plan, lambda _v: 5.0)
    reached = [len(ex.update(0.01 * k, ON_THE_POINT[:3]).reached) for k in range(100)]
    assert max(reached) == 1 and sum(reached) >= 90  # it still flies the loop: a pass per tick


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


@pytest.mark.timeout(120)
def test_a_jump_loop_over_a_reached_point_takes_a_tick_per_pass(tmp_path, hub):
    port = free_udp_port()
    proc = start_daemon(tmp_path, hub, port, {"loop": {"clock": "lockstep"}})
    nav = LockstepNav(hub.bus_config())
    try:
        url = f"udpout:127.0.0.1:{port}"
        gcs = ground_station(port)
        with MissionClient(url, connect_timeout_s=20.0) as mc:
            mc.upload(LOOP)
            for _ in range(100):
                nav.fly(5, lambda k: ON_THE_POINT)
                try:
                    mc.arm(True)
                    break
                except Exception:  # noqa: BLE001 - no nav in yet
                    continue
            mc.start(0)
        gcs.collect = []
        t0 = time.monotonic()
        nav.fly(TICKS, lambda k: ON_THE_POINT)
        elapsed = time.monotonic() - t0
        got = {"MISSION_ITEM_REACHED": 0, "STATUSTEXT": 0}
        while (m := gcs.recv_match(type=list(got), blocking=True, timeout=0.3)) is not None:
            got[m.get_type()] += 1
        reached, texts = got["MISSION_ITEM_REACHED"], got["STATUSTEXT"]
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb is not None and hb.system_status == 4  # MAV_STATE_ACTIVE: no failsafe
    finally:
        nav.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    jumps = len(re.findall(r"item 1: jump to 0", out))
    print(f"{TICKS} lock-step ticks in {elapsed:.2f} s: {jumps} jumps, {reached} MISSION_ITEM_REACHED, "
          f"{texts} STATUSTEXT")
    assert TICKS / 2 <= jumps <= TICKS + 2, jumps  # one pass per tick (it was 6): reach, jump, next tick
    assert reached <= REACHED_BURST + REACHED_RATE_PER_S * (elapsed + 1.0), (reached, elapsed)
    assert texts <= DAEMON_TEXT_BURST + DAEMON_TEXT_RATE_PER_S * (elapsed + 1.0), (texts, elapsed)  # no flood
