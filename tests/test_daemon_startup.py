"""Startup errors a user can act on: exit 2, the file / key / flag and the reason, never a traceback."""

import subprocess

import pytest
import yaml

from autopilot.sim.sil import daemon_command


def run_daemon(args, timeout=60):
    return subprocess.run(daemon_command() + args, capture_output=True, text=True, timeout=timeout)


def config_file(tmp_path, doc):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def assert_refused(p, *words):
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)


def test_non_utf8_config_names_the_file(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("vehicle:\n  m11: 1116.0  # Masse in kg, gem\xe4\xdf Datenblatt\n".encode("latin-1"))
    assert_refused(run_daemon(["--config", str(path)]), str(path), "UTF-8")


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:99999", "udpin:127.0.0.1:abc", "udpout:127.0.0.1", "tcp::14550"])
def test_bad_mavlink_flag_is_named(url):
    assert_refused(run_daemon(["--mavlink", url]), "--mavlink", url)


def test_bad_mavlink_connect_in_the_file_names_the_key(tmp_path):
    path = config_file(tmp_path, {"mavlink": {"connect": "udpin:0.0.0.0:70000"}})
    assert_refused(run_daemon(["--config", path]), "mavlink.connect", "70000")


def test_missing_signing_key_file_names_the_key(tmp_path):
    path = config_file(tmp_path, {"mavlink": {"signing_key": str(tmp_path / "nokey")},
                                  "state_dir": str(tmp_path / "state")})
    assert_refused(run_daemon(["--config", path]), "mavlink.signing_key", "nokey")


def test_unwritable_state_dir_names_the_key(tmp_path):
    (tmp_path / "afile").write_text("x")
    # Under a regular file nothing can be created, even as root (a chmod would not stop root).
    p = run_daemon(["--state-dir", str(tmp_path / "afile" / "state")])
    assert_refused(p, "--state-dir", "afile")


def test_typo_under_guidance_is_an_unknown_key(tmp_path):
    path = config_file(tmp_path, {"guidance": {"lookahed_m": 6.0}})
    p = run_daemon(["--config", path])
    assert_refused(p, path, "guidance.lookahed_m", "unknown key", "lookahead_m")  # the file, then the key
    assert "__init__" not in p.stderr


def test_a_bad_value_in_the_file_names_the_file(tmp_path):
    path = config_file(tmp_path, {"loop": {"rate_hz": -5}})
    assert_refused(run_daemon(["--config", path]), f"{path}: loop.rate_hz")


def test_a_bus_that_will_not_open_is_named_with_the_way_to_run_without_one(tmp_path):
    # a kernel interface that does not exist here (no vcan module is loaded for a name this long)
    p = run_daemon(["--state-dir", str(tmp_path / "s"), "--mavlink", "udpin:127.0.0.1:0",
                    "--can-interface", "socketcan", "--can-channel", "nosuchcan0"])
    assert_refused(p, "cannot open the CAN bus (socketcan nosuchcan0)", "auv-can-hub", "--can-interface virtual")


def test_empty_config_says_it_runs_on_defaults(tmp_path, caplog):
    from autopilot.daemon.config import load_config

    path = tmp_path / "empty.yaml"
    path.write_text("# nothing set yet\n")
    with caplog.at_level("WARNING", logger="autopilot"):
        c = load_config(path)
    assert c.source == str(path) and c.vehicle.m11 == load_config().vehicle.m11
    said = [r.getMessage() for r in caplog.records]
    assert any("empty" in n and "default" in n and str(path) in n for n in said), said
    caplog.clear()
    with caplog.at_level("WARNING", logger="autopilot"):
        load_config(config_file(tmp_path, {"loop": {"rate_hz": 50.0}}))
    assert not caplog.records  # a file that sets something is not reported


def test_overrun_message_tells_late_wakeup_from_compute():
    from autopilot.daemon.timing import describe_overrun

    late = describe_overrun(jitter_s=0.0113, exec_s=0.00012, period_s=0.01)
    assert "woke 11.30 ms late" in late and "computed 0.12 ms" in late and "wake-up" in late
    slow = describe_overrun(jitter_s=0.0001, exec_s=0.0142, period_s=0.01)
    assert "computed 14.20 ms" in slow and "compute" in slow.split(":")[-1]
    assert "wake-up" not in slow.split(":")[-1]


def test_no_plot_does_not_claim_plots(tmp_path):
    # auv-sim's closing line (issue 14, defect 9): it must say what it wrote, no more.
    import sys

    p = subprocess.run([sys.executable, "-m", "autopilot.sim.cli", "run", "--scenario", "line", "--plant", "python",
                        "--duration", "1", "--no-plot", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "summary.json" in p.stdout and "plots" not in p.stdout, p.stdout


# Links that cannot be opened (issue 20, defect 6): an unknown CAN interface exited 1 with a traceback,
# an unresolvable host or a refused connection exited 3 without naming the flag.
@pytest.mark.parametrize("flags,named", [
    (["--can-interface", "nosuch"], "--can-interface"),
    (["--can-interface", "socketcand", "--can-host", "nosuch.invalid", "--can-port", "29536"], "--can-host"),
    (["--can-interface", "socketcand", "--can-host", "127.0.0.1", "--can-port", "1"], "--can-port"),
    (["--can-port", "-5"], "--can-port"),
    (["--mavlink", "udpin:127.0.0.1:-5"], "negative"),
])
def test_a_can_link_that_cannot_be_opened_names_the_flag(tmp_path, flags, named):
    # the socketcand client retries its connection for 10 s by default: 0.5 s is enough here
    path = config_file(tmp_path, {"can": {"options": {"connect_timeout_s": 0.5}}})
    assert_refused(run_daemon(["--config", path, "--state-dir", str(tmp_path / "state"), *flags]), named)


@pytest.mark.parametrize("url", ["tcp:nosuch.invalid:5760", "tcp:127.0.0.1:1"])
def test_a_mavlink_link_that_cannot_be_opened_names_the_flag(tmp_path, url):
    from autopilot.links.can.hub import start_hub_process

    with start_hub_process() as hub:
        path = config_file(tmp_path, {"can": hub.bus_config(), "state_dir": str(tmp_path / "state")})
        assert_refused(run_daemon(["--config", path, "--mavlink", url]), "--mavlink (mavlink.connect)", url)
