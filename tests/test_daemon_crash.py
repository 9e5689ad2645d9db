"""Crash consistency: kill -9 the real daemon at random points of mission uploads and parameter writes.

After every restart the stored mission and parameters are the complete old or the complete new
ones (never a mix, never a half-written file), and a file damaged outside the daemon is reported
(moved aside, logged), never silently dropped.
"""

import json
import random
import signal
import threading
import time

import pytest

from autopilot.links.can.hub import start_hub_process
from autopilot.links.mavlink import storage
from autopilot.sim.sil import free_udp_port
from mission import model as mm
from mission.client import MissionClient
from tests.daemon_support import start_daemon

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

ROUNDS = 8
PARAM = "GUI_LOOKAHEAD"


@pytest.fixture
def hub():
    with start_hub_process() as h:
        yield h


def mission_of_round(r: int, n: int) -> mm.Mission:
    return mm.Mission(tuple(mm.waypoint(10.0 * r + 0.5 * i, float(i % 7), 2.0 + (r % 3)) for i in range(n)))


def stored(state):
    """What a restart would load: the mission and the parameter value (raises on a damaged file)."""
    mission = storage.load_mission_list(state, 0)
    raw = storage.read_json(state / "params.json")
    return mission.items, (raw or {}).get("values", {}).get(PARAM)


def upload_and_set(port, mission, value, connected, sent, errors):
    """Set the parameter, then upload; ``sent[0]`` counts the items the vehicle asked for."""
    def progress(seq, _n):
        sent[0] = seq

    try:
        with MissionClient(f"udpout:127.0.0.1:{port}", timeout_s=0.3, retries=1, connect_timeout_s=20.0) as c:
            c.connect()
            connected.set()
            c.set_param(PARAM, value)
            c.upload(mission, progress)
    except Exception as exc:  # noqa: BLE001 - the daemon is killed under it: any error is expected
        errors.append(exc)


def test_kill_9_during_uploads_and_parameter_writes_leaves_old_or_new(tmp_path, hub):
    rng = random.Random(14)
    state = tmp_path / "state"
    old_items, old_value = (), None
    outcomes = {"old": 0, "new": 0}
    for r in range(ROUNDS):
        port = free_udp_port()
        proc = start_daemon(tmp_path, hub, port)
        new = mission_of_round(r, rng.choice((200, 500, 1000)))
        value = 5.0 + 0.25 * r
        errors, connected, sent = [], threading.Event(), [0]
        worker = threading.Thread(target=upload_and_set, args=(port, new, value, connected, sent, errors))
        try:
            worker.start()
            # Kill at a random point of the protocol, not of the clock (the machine's load must not
            # decide which side of the commit is hit): after a random share of the items, or (one
            # round in three) just after the upload finished, while the files may still be written.
            assert connected.wait(30.0), "the daemon never answered"
            if r % 3 == 2:
                worker.join(timeout=30)
                time.sleep(rng.uniform(0.0, 0.005))
            else:
                target = rng.uniform(0.0, 1.0) * len(new.items)
                deadline = time.monotonic() + 30.0
                while sent[0] < target and worker.is_alive() and time.monotonic() < deadline:
                    time.sleep(0.0005)
        finally:
            proc.send_signal(signal.SIGKILL)
            out, _ = proc.communicate(timeout=20)
            worker.join(timeout=30)
        assert "corrupt" not in out.lower(), out  # the previous kill left nothing damaged
        items, param = stored(state)
        assert items in (old_items, new.items), f"round {r}: a mix of missions ({len(items)} items)"
        assert param in (old_value, value), (r, param)
        outcomes["new" if items == new.items and items != old_items else "old"] += 1
        assert not list(state.glob("*.corrupt-*"))
        old_items, old_value = items, param
    assert outcomes["new"] >= 1 and outcomes["old"] >= 1, outcomes  # both sides of the commit were hit

    # a file damaged outside the daemon (a disk, a user): reported and kept aside on restart
    text = (state / "mission.json").read_text() if (state / "mission.json").exists() else json.dumps(
        mission_of_round(99, 3).to_json())
    (state / "mission.json").write_text(text[: len(text) // 2])
    port = free_udp_port()
    proc = start_daemon(tmp_path, hub, port)
    try:
        with MissionClient(f"udpout:127.0.0.1:{port}", connect_timeout_s=20.0) as c:
            c.connect()
            assert c.download().items == ()  # starts with an empty mission...
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    assert "mission.json" in out and "corrupt" in out.lower(), out  # ...and says why
    aside = list(state.glob("mission.json.corrupt-*"))
    assert len(aside) == 1 and aside[0].read_text() == text[: len(text) // 2]
