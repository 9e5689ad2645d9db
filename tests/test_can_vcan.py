"""Integration: two real processes on a real bus.

Each test runs on the loopback socketcand hub (always, here) and on a kernel SocketCAN
``vcan0`` (marked ``vcan``; skipped where there is none; the test command runs them where a kernel
vcan0 can be had: ``python tools/kernel_can_run.py -- .venv/bin/python -m pytest -m vcan tests/``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import can
import pytest

from autopilot.links.can import faults as F
from autopilot.links.can import protocol as P
from autopilot.links.can.hub import start_hub_process
from autopilot.links.can.link import CanVehicleLink
from autopilot.links.can.peer import reference_state, reference_thrusts
from autopilot.links.can.validation import REJECT_REASONS, GroupReceiver
from autopilot.links.can.bus import socketcan_available
from autopilot.links.can.vehicle import CanNavPublisher
from tests.vcan_support import require_vcan


def vcan_available() -> bool:
    return socketcan_available("vcan0")


@pytest.fixture(scope="module")
def hub():
    h = start_hub_process("127.0.0.1", 0)
    yield h
    assert h.stop() == 0  # clean shutdown on SIGTERM


@pytest.fixture(params=[pytest.param("hub", id="hub"), pytest.param("vcan", id="vcan", marks=pytest.mark.vcan)])
def bus_config(request):
    if request.param == "vcan":
        require_vcan()
        return {"interface": "socketcan", "channel": "vcan0"}
    return request.getfixturevalue("hub").bus_config("vcan0")


class Peer:
    """``python -m autopilot.links.can.peer MODE`` as a child process."""

    def __init__(self, mode: str, cfg: dict, *extra: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "autopilot.links.can.peer", mode, "--bus", json.dumps(cfg),
                                      *extra], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if line.strip() != "ready":
            self.proc.kill()
            raise RuntimeError(f"peer did not start: {line!r}")

    def say(self, word: str) -> None:
        self.proc.stdin.write(word + "\n")
        self.proc.stdin.flush()

    def readline(self) -> str:
        return self.proc.stdout.readline()

    def finish(self, timeout: float = 30.0) -> dict:
        out, _ = self.proc.communicate(timeout=timeout)
        assert self.proc.returncode == 0
        lines = [ln for ln in out.splitlines() if ln.startswith("{")]
        return json.loads(lines[-1]) if lines else {}

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def decoded_state(tick: int) -> tuple[float, ...]:
    """The state as the receiver sees it after quantisation on the wire."""
    c = P.codec("nav")
    rx = GroupReceiver(c)
    out = None
    for fid, d in c.encode(P.nav_values(tick, tick * 0.01, reference_state(tick)), 0):
        out = rx.feed(fid, d) or out
    return tuple(out[n] for n in P.NAV_STATE_SIGNALS)


def wait_status(pub: CanNavPublisher, pred, timeout: float = 3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pub.poll()
        s = pub.latest_status()
        if s is not None and pred(s):
            return s
        time.sleep(0.005)
    return pub.latest_status()


def test_lockstep_roundtrip_between_processes_with_bus_logs(bus_config, tmp_path):
    peer = Peer("autopilot", bus_config, "--log", str(tmp_path / "autopilot.log"))
    pub = CanNavPublisher(bus_config, log_path=tmp_path / "bridge.asc")
    n = 60
    try:
        lat = []
        for k in range(n):
            t0 = time.perf_counter()
            pub.send_nav(k, k * 0.01, reference_state(k))
            cmd = pub.receive_commands(k, timeout_s=3.0)
            lat.append(time.perf_counter() - t0)
            assert cmd is not None, f"no command for tick {k}"
            assert cmd.tick == k and cmd.enable
            assert list(cmd.thrusts[:5]) == reference_thrusts(k, decoded_state(k))
        s = wait_status(pub, lambda s: s.loop_count == n)
        assert s.loop_count == n and s.mode == "MISSION" and s.armed
        assert all(v == 0 for v in s.rejections.values()) and 0 <= s.nav_age_s < 1.0
        assert pub.cmd_stats.rejected == 0 and pub.cmd_stats.groups == n
        assert pub.cmd_stats.ignored == 0  # the publisher's filter keeps nav traffic out
    finally:
        pub.close()
        result = peer.finish()
    assert result["answered"] == list(range(n))
    assert result["stats"]["rejected"] == 0 and result["stats"]["groups"] == n
    # both ends logged every frame in a standard format
    ap_log = list(can.LogReader(str(tmp_path / "autopilot.log")))
    br_log = list(can.LogReader(str(tmp_path / "bridge.asc")))
    nav_ids, cmd_ids = set(P.codec("nav").ids), set(P.codec("cmd").ids)
    assert sum(1 for m in ap_log if m.arbitration_id in nav_ids and m.is_rx) == 7 * n
    assert sum(1 for m in ap_log if m.arbitration_id in cmd_ids and not m.is_rx) == 4 * n
    assert sum(1 for m in br_log if m.arbitration_id in nav_ids and not m.is_rx) == 7 * n
    assert sum(1 for m in br_log if m.arbitration_id in cmd_ids and m.is_rx) == 4 * n
    lat.sort()
    print(f"\nround trip nav->cmd over {bus_config['interface']}: median {lat[n // 2] * 1e3:.2f} ms, "
          f"max {lat[-1] * 1e3:.2f} ms")


def test_faults_on_the_wire_are_rejected_counted_and_reported(bus_config):
    peer = Peer("autopilot", bus_config, "--stale-s", "0.2")
    pub = CanNavPublisher(bus_config)
    good = 0

    def send_good():
        nonlocal good
        pub.send_nav(good, good * 0.01, reference_state(good))
        assert pub.receive_commands(good, timeout_s=3.0) is not None, f"good tick {good} not answered"
        good += 1

    def frames(bad_tick):
        return pub.nav_frames(1000 + bad_tick, 0.0, reference_state(0))

    try:
        send_good()
        faulty = [
            lambda f: F.corrupt_checksum(f, 3, 2),
            lambda f: F.wrong_length(f, 1, 6),
            lambda f: F.non_finite(f, "Z"),
            lambda f: F.out_of_range(f, "R"),
            lambda f: F.drop_frame(f, 0),
        ]
        for i, make in enumerate(faulty):
            pub.send_frames(make(frames(i)))  # a real sender goes on with the next counter
            send_good()
        pub.send_frames([F.unknown_id_frame(0x10A)], advance_counter=False)
        send_good()
        pub.nav_counter = pub.nav_counter + 1  # a lost group: the next one skips a counter value
        pub.send_frames(frames(10))
        send_good()
        repeated = pub.nav_frames(1011, 0.0, reference_state(0), counter=(pub.nav_counter - 1) & 0xF)
        pub.send_frames(repeated, advance_counter=False)
        send_good()
        s = wait_status(pub, lambda s: s.loop_count == good)
        assert s.rejections == {"length": 1, "unknown_id": 1, "checksum": 1, "counter": 8, "value": 2,
                                "incomplete": 5}, s.rejections
        # stale: no nav for a while -> the autopilot reports the age of the last valid sample
        s = wait_status(pub, lambda s: s.faults & P.FAULT_NAV_STALE, timeout=3.0)
        assert s.faults & P.FAULT_NAV_STALE and s.nav_age_s >= 0.2
    finally:
        pub.close()
        result = peer.finish()
    assert all(t < 1000 for t in result["answered"]), result["answered"]
    assert result["answered"] == list(range(good))
    st = result["stats"]
    expected = {"bad_checksum": 1, "bad_length": 1, "non_finite": 1, "out_of_range": 1, "unknown_id": 1,
                "incomplete_group": 5, "skipped_counter": 1, "repeated_counter": 7}
    assert {r: st[r] for r in REJECT_REASONS} == expected


def _burst(bus_config: dict, groups: int, **link_kw) -> tuple[CanVehicleLink, dict]:
    link = CanVehicleLink(bus_config, **link_kw)
    peer = Peer("burst", bus_config, "--groups", str(groups))
    try:
        peer.say("go")
        sent = json.loads(peer.readline())  # the whole burst is on the bus; nothing was read yet
        deadline = time.monotonic() + 15.0
        now, idle_since, seen = 0.0, None, -1
        while time.monotonic() < deadline:  # read until the bus has been quiet for 0.3 s
            now += 0.01
            link.poll(now)
            total = link.stats.frames + link.stats.ignored
            if total != seen:
                seen, idle_since = total, time.monotonic()
            elif time.monotonic() - idle_since > 0.3:
                break
            time.sleep(0.001)
        peer.say("stop")
        peer.finish()
    finally:
        peer.kill()
    return link, sent


def test_burst_is_lossless_and_filters_keep_foreign_frames_out(bus_config):
    groups = 300
    link, sent = _burst(bus_config, groups)
    try:
        st = link.stats
        assert sent["sent_groups"] == groups and sent["foreign"] > 0
        assert st.groups == groups, st.as_dict()
        assert st.rejected == st.unknown_id == 1  # the one undefined id inside the nav range
        assert st.ignored == 0  # foreign ids and the extended id never reached the link
        assert st.frames == 7 * groups + 1
        assert link.latest_nav().tick == groups - 1
    finally:
        link.close()


@pytest.mark.vcan
def test_default_kernel_receive_buffer_would_drop_the_burst():
    """The control for the lossless test: without SO_RCVBUFFORCE the kernel drops frames."""
    require_vcan()
    link, _ = _burst({"interface": "socketcan", "channel": "vcan0", "receive_buffer_bytes": 0}, 300)
    try:
        assert link.stats.groups < 300
    finally:
        link.close()
