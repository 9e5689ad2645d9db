"""Fuzzing the vehicle side (issue 14, "What it must show").

A real server process on UDP loopback gets 20,000+ packets from four source ports: random bytes,
truncated and bit-flipped valid packets, and hostile valid ones (MISSION_COUNT with random counts,
PARAM_SET with NaN / inf / huge values, SET_MESSAGE_INTERVAL, DO_SET_MODE with random modes,
COMMAND_LONG with random commands). Meanwhile a ground station watches the heartbeat and another one
uploads a mission. Afterwards the process is alive, no heartbeat gap exceeded 1.5 s, the parameters
are byte for byte what they were, the mission is exactly the ground station's, and the arming state
never changed. The packets come from a seeded generator: a failure replays exactly.
"""

from __future__ import annotations

import math
import random
import socket
import threading
import time

import pytest

from autopilot.links.mavlink import storage
from autopilot.parameters import PARAMETERS
from mission import model as mm
from mission.client import MissionClient
from mission.mavlink2 import mavlink
from tests.mavlink_fixtures import Gcs, ServerProcess, read_state_mission

N_PACKETS = 20_000
N_PORTS = 4
SEED = 14
GCS_SYSIDS = (250, 251, 252)   # the genuine ground stations: never spoofed by the fuzzer
HUGE = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4e38, -3.4e38)


def _encoder(rng: random.Random) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    return mav


def _random_float(rng: random.Random) -> float:
    kind = rng.random()
    if kind < 0.3:
        return rng.choice(HUGE)
    if kind < 0.6:
        return float(rng.randint(-5, 300))
    return rng.uniform(-1e9, 1e9)


def _hostile(rng: random.Random, mav: mavlink.MAVLink):
    """One hostile but well-formed message (never a valid arm, a GCS heartbeat or a clear)."""
    names = [p.name for p in PARAMETERS]
    kind = rng.randrange(6)
    if kind == 0:
        return mav.mission_count_encode(1, rng.choice((0, 1)), rng.randint(1, 65535), rng.choice((0, 1, 2, 7, 255)))
    if kind == 1:
        name = rng.choice(names) if rng.random() < 0.7 else "X%d" % rng.randrange(10**6)
        return mav.param_set_encode(1, 1, name.encode(), rng.choice(HUGE), rng.randint(0, 10))
    if kind == 2:
        return mav.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                       float(rng.choice((0, 1, 24, 30, 33, 74, 245, rng.randrange(300)))),
                                       rng.choice((-1.0, 0.0, 1.0, 1e12, math.nan, rng.uniform(-1e7, 1e7))),
                                       *[_random_float(rng) for _ in range(5)])
    if kind == 3:
        base = float(rng.randrange(256)) if rng.random() < 0.7 else _random_float(rng)
        custom = float(rng.choice((rng.randrange(32), rng.randrange(2**32)))) if rng.random() < 0.8 \
            else _random_float(rng)
        return mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, base, custom,
                                       float(rng.randrange(16)), *[_random_float(rng) for _ in range(4)])
    if kind == 4:
        cmd = rng.randrange(65536)
        params = [_random_float(rng) for _ in range(7)]
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and params[0] in (0.0, 1.0):
            params[0] = 7.0  # a valid arm or disarm is a command, not an attack
        return mav.command_long_encode(1, rng.choice((0, 1)), cmd, rng.randrange(256), *params)
    return mav.mission_item_int_encode(1, 1, rng.randrange(5), rng.randrange(20), rng.randrange(65536),
                                       0, 1, *[_random_float(rng) for _ in range(4)], rng.randint(-2**31, 2**31 - 1),
                                       rng.randint(-2**31, 2**31 - 1), _random_float(rng), rng.choice((0, 1)))


def fuzz_packets(n: int, seed: int) -> list[bytes]:
    """``n`` datagrams: a quarter each of garbage, truncated, bit-flipped and hostile valid packets."""
    rng = random.Random(seed)
    mav = _encoder(rng)
    out = []
    for i in range(n):
        mav.srcSystem = rng.choice([s for s in range(2, 250)])
        mav.srcComponent = rng.randrange(256)
        kind = i % 4
        if kind == 0:
            out.append(rng.randbytes(rng.randint(1, 300)))
            continue
        packet = _hostile(rng, mav).pack(mav)
        if kind == 1:
            packet = packet[:rng.randint(1, len(packet) - 1)]
        elif kind == 2:
            flipped = bytearray(packet)
            for _ in range(rng.randint(1, 3)):
                flipped[rng.randrange(len(flipped))] ^= 1 << rng.randrange(8)
            packet = bytes(flipped)
        out.append(packet)
    return out


class HeartbeatWatch:
    """A ground station that records the arrival time and the armed flag of every vehicle HEARTBEAT."""

    def __init__(self, url: str):
        self.gcs = Gcs(url, sysid=GCS_SYSIDS[0])
        self.gcs.connect()
        self.beats: list[tuple[float, bool]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_hb = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_hb:
                self.gcs.heartbeat()
                next_hb = time.monotonic() + 0.5
            m = self.gcs.recv(["HEARTBEAT"], 0.1)
            if m is not None:
                self.beats.append((time.monotonic(), bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))

    def close(self):
        self._stop.set()
        self._thread.join(2)
        self.gcs.close()

    def max_gap(self, start: float, end: float) -> float:
        times = [start] + [t for t, _ in self.beats if start <= t <= end] + [end]
        return max(b - a for a, b in zip(times, times[1:]))

    def armed_flags(self, start: float, end: float) -> set[bool]:
        return {armed for t, armed in self.beats if start <= t <= end}


def send_flood(port: int, packets: list[bytes], chunk: int = 100, pause_s: float = 0.01,
               n_ports: int = N_PORTS) -> None:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n_ports)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        for i, packet in enumerate(packets):
            socks[i % n_ports].sendto(packet, ("127.0.0.1", port))
            if i % chunk == chunk - 1:
                time.sleep(pause_s)  # about the rate the server reads (8-10k datagrams/s): read, not dropped
    finally:
        for s in socks:
            s.close()


def test_fuzz_keeps_heartbeat_state_and_a_ground_station_upload(tmp_path):
    packets = fuzz_packets(N_PACKETS, SEED)
    arming = fuzz_packets(2_000, SEED + 1)
    first = mm.Mission((mm.waypoint(5, 5, 2), mm.waypoint(10, 0, 3)))
    second = mm.Mission(tuple(mm.waypoint(i, -i, 1 + i % 3) for i in range(1, 41)))
    with ServerProcess(tmp_path / "state", extra=["--mission-timeout", "0.3"]) as srv:
        with MissionClient(srv.url, source_system=GCS_SYSIDS[1], timeout_s=0.5) as c:
            c.upload(first)
            assert c.set_param("CTL_D1", 0.5) == 0.5
        params_before = (srv.state_dir / "params.json").read_bytes()
        watch = HeartbeatWatch(srv.url)
        try:
            uploaded = []

            def upload_during_fuzz():
                time.sleep(0.2)
                with MissionClient(srv.url, source_system=GCS_SYSIDS[2], timeout_s=0.5, retries=8) as c:
                    c.upload(second)
                uploaded.append(True)

            uploader = threading.Thread(target=upload_during_fuzz)
            t0 = time.monotonic()
            uploader.start()
            send_flood(srv.port, packets)
            flood_s = time.monotonic() - t0
            uploader.join(30)
            time.sleep(0.5)
            t1 = time.monotonic()
            assert srv.alive()
            assert uploaded == [True], "the ground station's upload during the fuzzing failed"
            gap = watch.max_gap(t0, t1)
            assert gap <= 1.5, f"heartbeat gap {gap:.2f} s during {t1 - t0:.1f} s of fuzzing"
            print(f"fuzz: {len(packets)} packets in {flood_s:.2f} s, worst heartbeat gap {gap:.2f} s")
            assert watch.armed_flags(t0, t1) == {False}, watch.beats[-10:]
            # the same flood while armed: random modes and commands never disarm
            operator = Gcs(srv.url, sysid=GCS_SYSIDS[1])
            operator.connect()
            ack = operator.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=5.0)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
            operator.close()
            time.sleep(0.3)
            t2 = time.monotonic()
            send_flood(srv.port, arming)
            time.sleep(1.2)
            t3 = time.monotonic()
            assert watch.armed_flags(t2, t3) == {True}, watch.beats[-10:]
            assert watch.max_gap(t2, t3) <= 1.5, watch.beats[-10:]
        finally:
            watch.close()
        assert srv.alive()
        assert (srv.state_dir / "params.json").read_bytes() == params_before
        assert read_state_mission(srv.state_dir).same(second.normalized())
        for mission_type in (1, 2):  # fence and rally: still empty
            assert len(storage.load_mission_list(srv.state_dir, mission_type)) == 0
        assert not list(srv.state_dir.glob("*.corrupt-*"))


@pytest.mark.parametrize("seed", (201, 202, 203))
def test_six_uploads_during_a_flood_from_eight_sockets_are_all_accepted(tmp_path, seed):
    """Issue 20: the flood from 8 source sockets (8 peers the vehicle never heard as ground stations,
    their state changes denied), and 6 ground-station uploads in a row meanwhile: 6 of 6 accepted."""
    packets = fuzz_packets(20_000, seed)
    missions = [mm.Mission(tuple(mm.waypoint(k + i, -i, 1 + i % 3) for i in range(1, 11))) for k in range(6)]
    with ServerProcess(tmp_path / "state", extra=["--mission-timeout", "0.3"]) as srv:
        accepted, ended, flooding = [], [], threading.Event()

        def uploads():
            flooding.wait(5)
            for k, mission in enumerate(missions):
                with MissionClient(srv.url, source_system=GCS_SYSIDS[k % 3], timeout_s=0.5, retries=8) as c:
                    c.upload(mission)
                ended.append(time.monotonic())
                if read_state_mission(srv.state_dir).same(mission.normalized()):
                    accepted.append(k)

        uploader = threading.Thread(target=uploads)
        uploader.start()
        flooding.set()
        t0 = time.monotonic()
        send_flood(srv.port, packets, n_ports=8)
        flood_s = time.monotonic() - t0
        uploader.join(60)
        assert srv.alive()
        assert not uploader.is_alive() and accepted == list(range(6)), accepted
        during = sum(t < t0 + flood_s for t in ended)
        assert during >= 3, f"only {during} uploads ended during the {flood_s:.2f} s flood"
        print(f"fuzz seed {seed}: {len(packets)} packets from 8 sockets in {flood_s:.2f} s, 6 of 6 uploads "
              f"accepted, {during} of them during the flood")
