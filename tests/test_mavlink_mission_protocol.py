"""The mission protocol against a real server process over UDP loopback (pymavlink ground side).

Every negative test uploads a known mission first and checks afterwards that it is intact, both
over the link (download) and in the persisted state file.
"""

from __future__ import annotations

import math
from pathlib import Path
import socket
import time

import pytest

from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission

TIMEOUT = 0.3  # server-side item timeout for these tests (the default is the spec's 1.5 s)
RETRIES = 2


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("mission_state")
    with ServerProcess(d, extra=["--mission-timeout", str(TIMEOUT), "--mission-retries", str(RETRIES),
                                 "--max-items", "1000"]) as s:
        yield s


@pytest.fixture
def client(server):
    with MissionClient(server.url, timeout_s=0.5, retries=4) as c:
        yield c


def baseline(n: int = 5) -> mm.Mission:
    items = [mm.change_speed(1.2)] + [mm.waypoint(10.0 * i, -5.0 * i, 2.0 + i, 3.0) for i in range(n - 2)]
    return mm.Mission(tuple(items + [mm.return_to_launch()]))


def assert_intact(server, client, expected: mm.Mission):
    assert server.alive()
    got = client.download()
    assert got.same(expected.normalized()), "mission changed over the link"
    assert read_state_mission(server.state_dir).same(expected.normalized()), "persisted mission changed"


def test_upload_download_identical_and_persisted(server, client):
    o = mm.Origin()
    lat, lon = o.to_latlon(120.0, 80.0)
    m = mm.Mission(baseline().items + (mm.MissionItem(16, 6, 0, 2.5, 0, 90.0, lat, lon, -7.25),
                                       mm.MissionItem(16, 0, 0, 0, 0, math.nan, lat, lon, -3.5)))
    client.upload(m)
    assert_intact(server, client, m)


def test_thousand_items_each_way(server, client):
    # the wall-clock target (1000 items < 1 s each way) is auv-bench mavlink's: a test on a loaded
    # machine failed it 2 of 3 times; here, that a long list goes up and comes back whole
    m = mm.Mission(tuple(mm.waypoint(0.5 * i, 0.25 * i, 1 + (i % 50), 2.0) for i in range(1000)))
    client.upload(m)
    assert client.download().same(m.normalized())


def _ack_for(server, items: list[mm.MissionItem], count: int | None = None, mission_type: int = 0):
    """Upload by hand; answer each request; return the final MISSION_ACK type (or None)."""
    g = Gcs(server.url, sysid=251)
    try:
        g.connect()
        g.mav.mission_count_send(1, 1, len(items) if count is None else count, mission_type)
        while True:
            m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 2.0)
            if m is None or m.get_type() == "MISSION_ACK":
                return None if m is None else m.type
            it = items[m.seq]
            g.mav.mission_item_int_send(1, 1, m.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
                                        it.param4, it.x_int(), it.y_int(), it.z, mission_type)
    finally:
        g.close()


@pytest.mark.parametrize("bad, result", [
    (mm.waypoint(1, 1, 150.0), mavlink.MAV_MISSION_INVALID_PARAM7),              # below the depth limit
    (mm.MissionItem(16, 7, 0, 0, 0, 0, 1, 1, 1), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    (mm.MissionItem(22, 3, 0, 0, 0, 0, 1, 1, 1), mavlink.MAV_MISSION_UNSUPPORTED),   # NAV_TAKEOFF
    (mm.MissionItem(177, 2, 9, 3), mavlink.MAV_MISSION_INVALID_PARAM1),             # DO_JUMP to no item
    (mm.MissionItem(16, 1, 0, -4, 0, 0, 1, 1, 1), mavlink.MAV_MISSION_INVALID_PARAM2),
    (mm.MissionItem(16, 1, -1, 6, 0, 0, 1, 1, 1), mavlink.MAV_MISSION_INVALID_PARAM1),  # negative hold
    (mm.change_speed(9.0), mavlink.MAV_MISSION_INVALID_PARAM2),
])
def test_bad_item_refused_with_right_result_previous_intact(server, client, bad, result):
    base = baseline()
    client.upload(base)
    items = [mm.waypoint(1, 1, 1), mm.waypoint(2, 2, 2), bad, mm.waypoint(3, 3, 3)]
    assert _ack_for(server, items) == result
    assert_intact(server, client, base)


def test_too_many_items_no_space(server, client):
    base = baseline()
    client.upload(base)
    assert _ack_for(server, [mm.waypoint(1, 1, 1)] * 1001) == mavlink.MAV_MISSION_NO_SPACE
    with pytest.raises(MissionError, match="NO_SPACE"):
        client.upload(mm.Mission(tuple(mm.waypoint(1, 1, 1) for _ in range(1001))))
    assert_intact(server, client, base)


def test_silent_client_mid_upload_then_retry(server, client):
    base = baseline()
    client.upload(base)
    g = Gcs(server.url, sysid=252)
    g.connect()
    g.mav.mission_count_send(1, 1, 10, 0)
    requests = []
    end = time.monotonic() + TIMEOUT * (RETRIES + 3)
    ack = None
    while time.monotonic() < end:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.2)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            ack = m
            break
        requests.append(m.seq)
        if len(requests) == 1:  # answer item 0, then go silent
            it = mm.waypoint(9, 9, 9)
            g.mav.mission_item_int_send(1, 1, 0, it.frame, it.command, 0, 1, 0, 0, 0, 0, it.x_int(), it.y_int(),
                                        it.z, 0)
    g.close()
    # the vehicle re-requested item 1 (retries), then gave up with OPERATION_CANCELLED
    assert requests[0] == 0 and requests.count(1) == RETRIES + 1, requests
    assert ack is not None and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert_intact(server, client, base)
    # and a new upload goes through
    new = baseline(7)
    client.upload(new)
    assert_intact(server, client, new)


def test_out_of_order_and_duplicate_items(server, client):
    base = baseline()
    client.upload(base)
    g = Gcs(server.url, sysid=253)
    g.connect()
    new = [mm.waypoint(i, i, i) for i in range(4)]

    def send(seq):
        it = new[seq]
        g.mav.mission_item_int_send(1, 1, seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
                                    it.param4, it.x_int(), it.y_int(), it.z, 0)

    g.mav.mission_count_send(1, 1, 4, 0)
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 0
    send(2)  # out of order: the vehicle asks again for 0
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 0
    send(0)
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 1
    send(0)  # duplicate: asks again for 1
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 1
    # nothing accepted yet: the previous mission is still the active one
    assert read_state_mission(server.state_dir).same(base.normalized())
    send(1)
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 2
    send(2)
    assert g.recv("MISSION_REQUEST_INT", 2).seq == 3
    g.mav.mission_item_int_send(1, 1, 7, 1, 16, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0)  # beyond count
    ack = g.recv("MISSION_ACK", 2)
    g.close()
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert_intact(server, client, base)


def test_garbage_and_truncated_packets(server, client):
    base = baseline()
    client.upload(base)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rnd = __import__("random").Random(1234)
    g = Gcs(server.url, sysid=254)
    good = g.mav.mission_count_encode(1, 1, 3, 0).pack(g.mav)
    item = g.mav.mission_item_int_encode(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0, 0, 0, 500.0, 0).pack(g.mav)
    for i in range(300):
        kind = i % 4
        if kind == 0:
            data = bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 300)))
        elif kind == 1:
            data = good[: rnd.randint(1, len(good) - 1)]
        elif kind == 2:
            data = b"\xfd" + bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 280)))
        else:
            b = bytearray(item)
            b[rnd.randrange(len(b))] ^= 0xFF  # corrupt one byte (bad CRC)
            data = bytes(b)
        s.sendto(data, ("127.0.0.1", server.port))
    s.close()
    g.close()
    # The server reads its socket in order: once it has answered a request sent after the garbage,
    # it has consumed all of it. (A fixed sleep here failed once under load: the check then raced
    # the backlog.)
    probe = Gcs(server.url, sysid=253)
    probe.connect()
    probe.mav.mission_request_list_send(1, 1, 0)
    count = probe.recv("MISSION_COUNT", 10.0)
    probe.close()
    assert count is not None and count.count == len(base.items)
    assert_intact(server, client, base)


def test_legacy_mission_item_and_request(server, client):
    base = baseline()
    g = Gcs(server.url, sysid=249)
    g.connect()
    g.mav.mission_count_send(1, 1, len(base), 0)
    legacy_req = 0
    while True:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 2)
        assert m is not None
        if m.get_type() == "MISSION_ACK":
            assert m.type == mavlink.MAV_MISSION_ACCEPTED
            break
        legacy_req += m.get_type() == "MISSION_REQUEST"
        it = base.items[m.seq]
        g.mav.mission_item_send(1, 1, m.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
                                it.param4, it.x, it.y, it.z, 0)
    assert legacy_req >= len(base) - 1  # after a legacy item the vehicle asks with MISSION_REQUEST
    # legacy download
    g.mav.mission_request_list_send(1, 1, 0)
    n = g.recv("MISSION_COUNT", 2).count
    got = []
    for seq in range(n):
        g.mav.mission_request_send(1, 1, seq, 0)
        m = g.recv("MISSION_ITEM", 2, lambda m: m.seq == seq)
        got.append(mm.MissionItem(m.command, m.frame, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z))
    g.mav.mission_ack_send(1, 1, 0, 0)
    g.close()
    assert mm.Mission(tuple(got)).same(base.normalized())
    assert_intact(server, client, base)


def test_mission_types_kept_apart(server, client):
    base = baseline()
    client.upload(base)
    rally = mm.Mission((mm.MissionItem(mm.CMD_NAV_RALLY_POINT, 6, 0, 0, 0, 0, 0.001, 0.002, -2.0, mission_type=2),),
                       mm.MISSION_TYPE_RALLY)
    fence = mm.Mission(tuple(mm.MissionItem(mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 6, 3, 0, 0, 0, la, lo, 0,
                                            mission_type=1) for la, lo in [(0, 0), (0.001, 0), (0, 0.001)]),
                       mm.MISSION_TYPE_FENCE)
    client.upload(rally)
    client.upload(fence)
    assert client.download(2).same(rally.normalized())
    assert client.download(1).same(fence.normalized())
    assert_intact(server, client, base)
    # a mission item in a rally list is refused; the rally list stays
    with pytest.raises(MissionError, match="UNSUPPORTED"):
        client.upload(mm.Mission((mm.waypoint(1, 1, 1, 0),), 2))
    assert client.download(2).same(rally.normalized())
    client.clear(1)
    assert len(client.download(1)) == 0 and len(client.download(2)) == 1
    assert_intact(server, client, base)


def test_clear_set_current_and_denied_while_running(server, client):
    base = baseline()
    client.upload(base)
    g = Gcs(server.url, sysid=248)
    g.connect()
    assert g.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 2).result == mavlink.MAV_RESULT_ACCEPTED
    assert g.recv("MISSION_CURRENT", 2, lambda m: m.seq == 2) is not None
    assert g.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 99).result == mavlink.MAV_RESULT_DENIED
    g.mav.mission_set_current_send(1, 1, 3)
    mc = g.recv("MISSION_CURRENT", 2, lambda m: m.seq == 3)
    assert mc is not None and mc.total == len(base)
    # running: uploads and clears are DENIED, mission intact
    client.arm(True)
    client.start(0)
    mc = g.recv("MISSION_CURRENT", 2, lambda m: m.mission_state == mavlink.MISSION_STATE_ACTIVE)
    assert mc is not None and mc.seq == 0
    with pytest.raises(MissionError, match="DENIED"):
        client.upload(baseline(8))
    with pytest.raises(MissionError, match="DENIED"):
        client.clear()
    client.arm(False)
    assert_intact(server, client, base)
    client.clear()
    assert len(client.download()) == 0 and len(read_state_mission(server.state_dir)) == 0
    # MISSION_START with no mission: DENIED
    assert g.command(mavlink.MAV_CMD_MISSION_START, 0, 0).result == mavlink.MAV_RESULT_DENIED
    g.close()


def test_lost_final_ack_is_repeated(server, client):
    base = baseline(3)
    g = Gcs(server.url, sysid=247)
    g.connect()
    g.mav.mission_count_send(1, 1, len(base), 0)
    last = None
    while True:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 2)
        if m.get_type() == "MISSION_ACK":
            break
        it = base.items[m.seq]
        last = (m.seq, it)
        g.mav.mission_item_int_send(1, 1, m.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
                                    it.param4, it.x_int(), it.y_int(), it.z, 0)
    # pretend the ACK was lost: send the last item again; the vehicle acknowledges again
    seq, it = last
    g.mav.mission_item_int_send(1, 1, seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3, it.param4,
                                it.x_int(), it.y_int(), it.z, 0)
    assert g.recv("MISSION_ACK", 2).type == mavlink.MAV_MISSION_ACCEPTED
    g.close()
    assert_intact(server, client, base)


def test_mission_survives_restart_and_kill(tmp_path):
    base = baseline(6)
    s = ServerProcess(tmp_path).start()
    try:
        with MissionClient(s.url, timeout_s=0.5) as c:
            c.upload(base)
        s.kill9()  # no clean shutdown
        s = ServerProcess(tmp_path).start()
        with MissionClient(s.url, timeout_s=0.5) as c:
            assert c.download().same(base.normalized())
            # a cut link mid-upload, then a crash: the old mission is what comes back
            g = Gcs(s.url, sysid=246)
            g.connect()
            g.mav.mission_count_send(1, 1, 4, 0)
            assert g.recv("MISSION_REQUEST_INT", 2).seq == 0
            g.close()
        s.kill9()
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        assert not leftovers
        s = ServerProcess(tmp_path).start()
        with MissionClient(s.url, timeout_s=0.5) as c:
            assert c.download().same(base.normalized())
    finally:
        s.stop()


def test_corrupt_state_file_does_not_crash(tmp_path):
    (tmp_path / "mission.json").write_text("{not json")
    with ServerProcess(tmp_path) as s:
        with MissionClient(s.url, timeout_s=0.5) as c:
            assert len(c.download()) == 0
            c.upload(baseline())
            assert c.download().same(baseline().normalized())


def test_kill_during_uploads_never_corrupts(tmp_path):
    """SIGKILL the vehicle while a GCS process uploads 1000-item missions: after each restart the
    mission is the previous one or the one being uploaded, never a mix or a broken file; an upload
    the GCS saw acknowledged is the one stored; and both outcomes happen (the kill falls before the
    commit in some rounds, after it in others: killed by the uploader's progress, not the clock)."""
    import random
    import subprocess
    import sys

    rnd = random.Random(7)
    versions = [mm.Mission(tuple(mm.waypoint(float(v), float(i % 97), 1.0 + (i % 20)) for i in range(1000)))
                for v in range(7)]
    outcomes = {"old": 0, "new": 0}
    s = ServerProcess(tmp_path).start()
    try:
        with MissionClient(s.url, timeout_s=0.5) as c:
            c.upload(versions[0])
        stored = versions[0]
        for k in range(1, len(versions)):
            code = (f"import sys\nsys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})\n"
                    f"from mission.client import MissionClient\nfrom mission import model as mm\n"
                    f"m = mm.Mission(tuple(mm.waypoint({float(k)}, float(i % 97), 1.0 + (i % 20)) for i in range(1000)))\n"
                    f"with MissionClient({s.url!r}, timeout_s=0.3, retries=1) as c:\n"
                    f"    print('up', flush=True)\n"
                    f"    while True:\n"
                    f"        c.upload(m)\n"
                    f"        print('done', flush=True)\n")
            gcs = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True)
            assert gcs.stdout.readline().strip() == "up", gcs.stderr.read()
            if k % 2 == 0:  # after an acknowledged upload (and a little into the next)
                assert gcs.stdout.readline().strip() == "done", gcs.stderr.read()
            time.sleep(rnd.uniform(0.0, 0.05))
            s.kill9()
            gcs.kill()
            out, _ = gcs.communicate(timeout=5)
            acknowledged = k % 2 == 0 or "done" in out
            s = ServerProcess(tmp_path).start()
            with MissionClient(s.url, timeout_s=0.5) as c:
                got = c.download()
            new = got.same(versions[k].normalized())
            assert new or got.same(stored.normalized()), f"round {k}: not a whole mission"
            assert new or not acknowledged, f"round {k}: an acknowledged upload was lost"
            outcomes["new" if new else "old"] += 1
            stored = versions[k] if new else stored
            assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    finally:
        s.stop()
    assert outcomes["new"] >= 1 and outcomes["old"] >= 1, outcomes  # both sides of the commit were hit
