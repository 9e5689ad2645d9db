"""MAVLink 2 signing: with a key set, unsigned or wrongly signed packets change nothing."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from autopilot.links.mavlink.server import load_signing_key
from mission import formats
from mission import model as mm
from mission.client import MissionClient, MissionError
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission

KEY = bytes(range(32))
EXAMPLE = Path(mm.__file__).parent / "examples" / "box.yaml"


@pytest.fixture(scope="module")
def signed(tmp_path_factory):
    d = tmp_path_factory.mktemp("signed")
    keyfile = d / "key.hex"
    keyfile.write_text(KEY.hex() + "\n")
    with ServerProcess(d / "state", extra=["--signing-key", str(keyfile)]) as s:
        s.keyfile = keyfile
        yield s


def test_key_file_formats(tmp_path):
    (tmp_path / "a").write_bytes(KEY)
    (tmp_path / "b").write_text(KEY.hex())
    (tmp_path / "c").write_text("my passphrase\n")
    assert load_signing_key(tmp_path / "a") == KEY == load_signing_key(tmp_path / "b")
    import hashlib
    assert load_signing_key(tmp_path / "c") == hashlib.sha256(b"my passphrase").digest()


def test_signed_client_works_unsigned_and_wrong_key_change_nothing(signed):
    box = formats.load(EXAMPLE)
    with MissionClient(signed.url, signing_key=KEY, timeout_s=0.5) as c:
        c.upload(box)
        assert c.download().same(box.normalized())
        assert c.set_param("CTL_D1", 0.5) == 0.5
    params_before = (signed.state_dir / "params.json").read_text()
    for key in (None, bytes(32)):  # unsigned, then signed with the wrong key
        g = Gcs(signed.url, sysid=99, signing_key=key)
        for _ in range(3):
            g.heartbeat()
            g.mav.mission_clear_all_send(1, 1, 0)
            g.mav.mission_count_send(1, 1, 1, 0)
            g.mav.mission_item_int_send(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0, 0, 0, 1.0, 0)
            g.mav.param_set_send(1, 1, b"CTL_D1", 9.0, mavlink.MAV_PARAM_TYPE_REAL32)
            g.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            g.mav.set_position_target_local_ned_send(0, 1, 1, 1, 2552, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0)
            time.sleep(0.05)
        # no answer to the unsigned/wrongly signed requests
        assert g.recv(["COMMAND_ACK", "MISSION_ACK", "MISSION_REQUEST_INT"], 0.5,
                      lambda m: m.target_system == 99) is None
        g.close()
    assert read_state_mission(signed.state_dir).same(box.normalized())
    assert (signed.state_dir / "params.json").read_text() == params_before
    with MissionClient(signed.url, signing_key=KEY, timeout_s=0.5) as c:
        assert c.get_param("CTL_D1") == 0.5
        assert c.download().same(box.normalized())
        # not armed by the unsigned ARM: a MISSION_START is DENIED
        with pytest.raises(MissionError, match="DENIED"):
            c.start()


def test_unsigned_client_gets_nothing_done(signed):
    with pytest.raises(MissionError):
        with MissionClient(signed.url, timeout_s=0.3, retries=1) as c:
            c.clear()
    assert len(read_state_mission(signed.state_dir)) > 0


def test_auv_mission_with_signing_key(signed, tmp_path):
    exe = Path(sys.executable).parent / "auv-mission"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "mission.cli"]
    small = tmp_path / "two.yaml"
    small.write_text("items:\n  - waypoint: {north: 5, east: 5, depth: 3}\n  - return: true\n")
    r = subprocess.run(cmd + ["upload", str(small), "--connect", signed.url, "--signing-key", str(signed.keyfile)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert len(read_state_mission(signed.state_dir)) == 2
    r = subprocess.run(cmd + ["clear", "--connect", signed.url, "--timeout", "0.3", "--retries", "1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1
    assert len(read_state_mission(signed.state_dir)) == 2


def test_replayed_signed_packet_is_rejected(signed):
    import socket

    g = Gcs(signed.url, sysid=98, signing_key=KEY)
    g.connect()
    heartbeat = _heartbeat(g)  # encoded first: a stream's timestamps only go up
    raw = g.mav.param_set_encode(1, 1, b"CTL_D2", 0.7, mavlink.MAV_PARAM_TYPE_REAL32).pack(g.mav)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.sendto(heartbeat, ("127.0.0.1", signed.port))  # commands come from ground stations only
    sock.sendto(raw, ("127.0.0.1", signed.port))  # a genuine signed packet: accepted
    assert g.recv("PARAM_VALUE", 2, lambda m: m.param_id == "CTL_D2").param_value == pytest.approx(0.7)
    with MissionClient(signed.url, signing_key=KEY, timeout_s=0.5) as c:
        assert c.set_param("CTL_D2", 0.3) == pytest.approx(0.3)
        sock.sendto(raw, ("127.0.0.1", signed.port))  # the same bytes again: a replay
        time.sleep(0.3)
        assert c.get_param("CTL_D2") == pytest.approx(0.3)
    sock.close()
    g.close()


def _heartbeat(g) -> bytes:
    """A signed GCS HEARTBEAT of ``g``'s stream (commands are taken from ground stations only)."""
    return g.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(g.mav)


def _captured_param_set(port: int, value: float, sysid: int) -> bytes:
    """A genuine signed PARAM_SET CTL_D2=value, sent once (accepted) and returned for a replay."""
    import socket

    g = Gcs(f"udpout:127.0.0.1:{port}", sysid=sysid, signing_key=KEY)
    g.connect()
    raw = _heartbeat(g) + g.mav.param_set_encode(1, 1, b"CTL_D2", value, mavlink.MAV_PARAM_TYPE_REAL32).pack(g.mav)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.sendto(raw, ("127.0.0.1", port))  # both in one datagram: the replay repeats both
    assert g.recv("PARAM_VALUE", 2, lambda m: m.param_id == "CTL_D2").param_value == pytest.approx(value)
    g.close()
    return raw


@pytest.mark.parametrize("restart", ["sigterm", "kill9"])
def test_signed_packet_from_before_a_restart_is_not_accepted_after_it(tmp_path, restart):
    """Issue 14, defect 4: the signing timestamps persist (every few seconds and at shutdown), so a
    packet captured before a restart is a replay after it too."""
    import socket

    keyfile = tmp_path / "key.hex"
    keyfile.write_text(KEY.hex())
    srv = ServerProcess(tmp_path / "state", extra=["--signing-key", str(keyfile)]).start()
    try:
        raw = _captured_param_set(srv.port, 0.7, sysid=97)
        with MissionClient(srv.url, signing_key=KEY, timeout_s=0.5) as c:
            assert c.set_param("CTL_D2", 0.3) == pytest.approx(0.3)
        if restart == "kill9":
            time.sleep(2.5)  # the periodic save (at most every 2 s) has happened
            srv.kill9()
        port = srv.port
        srv.stop()
        assert (tmp_path / "state" / "signing.json").exists()
        srv = ServerProcess(tmp_path / "state", port=port, extra=["--signing-key", str(keyfile)]).start()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(raw, ("127.0.0.1", srv.port))  # the captured bytes, after the restart
        time.sleep(0.3)
        with MissionClient(srv.url, signing_key=KEY, timeout_s=0.5) as c:
            assert c.get_param("CTL_D2") == pytest.approx(0.3)
            # and a new signed client still works at once
            assert c.set_param("CTL_D2", 0.4) == pytest.approx(0.4)
    finally:
        srv.stop()


def test_new_signing_key_prints_the_steps_and_a_ground_station_with_the_passphrase_commands(tmp_path):
    """``auv-autopilot --new-signing-key PATH``: the file the daemon reads, the config line, and the
    passphrase MAVProxy / QGroundControl take (their key is its SHA-256, MAVProxy's passphrase_to_key)."""
    import hashlib
    import os
    import re

    from autopilot.sim.sil import daemon_command

    path = tmp_path / "vehicle.key"
    r = subprocess.run(daemon_command() + ["--new-signing-key", str(path)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert f"signing_key: {path}" in r.stdout and os.stat(path).st_mode & 0o777 == 0o600
    passphrase = re.search(r"signing setup (\S+)", r.stdout).group(1)
    assert f"signing key {passphrase}" in r.stdout and "QGroundControl" in r.stdout
    again = subprocess.run(daemon_command() + ["--new-signing-key", str(path)], capture_output=True, text=True,
                           timeout=30)
    assert again.returncode == 2 and "kept" in again.stderr and passphrase in path.read_text()  # not replaced
    with ServerProcess(tmp_path / "state", extra=["--signing-key", str(path)]) as s:
        key = hashlib.sha256(passphrase.encode()).digest()
        with MissionClient(s.url, signing_key=key, timeout_s=0.5) as c:
            assert c.set_param("CTL_D1", 0.45) == pytest.approx(0.45)


KILL_AFTER_S = (2.0, 1.0, 0.5)  # how long each trial's stream has run when the vehicle is killed
ROUNDS = 10


def _open_stream(port: int, sysid: int, value: float):
    """A new signed stream: a GCS HEARTBEAT and a PARAM_SET CTL_D2=value from a socket of its own;
    returns the captured datagrams (for the replay) after the vehicle took them."""
    import socket

    mav = Gcs(f"udpout:127.0.0.1:{port}", sysid=sysid, signing_key=KEY).mav
    raw = [mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav),
           mav.param_set_encode(1, 1, b"CTL_D2", value, mavlink.MAV_PARAM_TYPE_REAL32).pack(mav)]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for datagram in raw:
            sock.sendto(datagram, ("127.0.0.1", port))
            time.sleep(0.02)
    return raw


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_stream_killed_in_its_first_seconds_cannot_be_replayed(tmp_path):
    """Issue 20, defect 4: a signed stream not yet in signing.json when the vehicle was killed -9 was
    replayable after the restart (5 of 10 at 1 s). Each round opens three streams, 2 s, 1 s and 0.5 s
    before a kill -9, then replays each one's captured bytes to the restarted vehicle: ROUNDS trials
    per delay, each replay refused (the parameter it sets stays as a ground station set it)."""
    import socket

    keyfile = tmp_path / "key.hex"
    keyfile.write_text(KEY.hex())
    extra = ["--signing-key", str(keyfile)]
    srv = ServerProcess(tmp_path / "state", extra=extra).start()
    replayed = {d: 0 for d in KILL_AFTER_S}
    try:
        for r in range(ROUNDS):
            t0 = time.monotonic()
            streams = {}
            for i, delay in enumerate(KILL_AFTER_S):
                time.sleep(max(0.0, t0 + KILL_AFTER_S[0] - delay - time.monotonic()))
                streams[delay] = _open_stream(srv.port, 100 + 3 * r + i, 0.5 + 0.01 * (3 * r + i))
            time.sleep(max(0.0, t0 + KILL_AFTER_S[0] - time.monotonic()))
            srv.kill9()
            srv = ServerProcess(tmp_path / "state", port=srv.port, extra=extra).start()
            with MissionClient(srv.url, signing_key=KEY, timeout_s=0.5) as c:
                # every stream was taken before the kill: the last one's value is in force
                assert c.get_param("CTL_D2") == pytest.approx(0.5 + 0.01 * (3 * r + 2))
                c.set_param("CTL_D2", 0.3)
                for delay, raw in streams.items():
                    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                        for datagram in raw:
                            sock.sendto(datagram, ("127.0.0.1", srv.port))
                    time.sleep(0.1)
                    if c.get_param("CTL_D2") != pytest.approx(0.3):
                        replayed[delay] += 1
                        c.set_param("CTL_D2", 0.3)
    finally:
        srv.stop()
    assert replayed == {d: 0 for d in KILL_AFTER_S}, replayed
