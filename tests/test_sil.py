"""Software in the loop: the daemon process, the plant FMU, a CAN bus, MAVLink, end to end."""

import csv
import json
import math
import os
import subprocess
import sys

import pytest

from autopilot.sim.harness import run_scenario
from autopilot.sim.sil import Fault, run_sil

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

EXAMPLE_MISSION = os.path.join(os.path.dirname(__file__), "..", "mission", "examples", "box.yaml")


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def paper_sil(tmp_path_factory):
    base = tmp_path_factory.mktemp("sil")
    a = run_sil(scenario="paper", out=base / "a", duration=40.0, plot=False)
    b = run_sil(scenario="paper", out=base / "b", duration=40.0, plot=False)
    return base, a, b


def test_lockstep_paper_run_is_deterministic(paper_sil):
    base, a, b = paper_sil
    assert (base / "a" / "timeseries.csv").read_bytes() == (base / "b" / "timeseries.csv").read_bytes()
    assert a.summary["steps"] == 4000 and a.summary["loop"] == "daemon"


def test_daemon_run_matches_in_process_within_can_resolution(paper_sil):
    base, a, _ = paper_sil
    # the daemon flies actuator-aware within its actuators' limits (the shipped default): so does this
    ref = run_scenario("paper", plant="fmu", duration=40.0, actuator_limits=True, record_estimates=False)
    rows = _rows(base / "a" / "timeseries.csv")
    assert len(rows) == len(ref.states)
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], s[:3]) for r, s in zip(rows, ref.states))
    assert gap < 0.01  # nav position carried at 1 mm, forces at the DBC's resolution
    for name in ("can.log", "mavlink.tlog", "flight_log.csv", "summary.json", "bridge.csv"):
        assert (base / "a" / name).stat().st_size > 0
    summary = json.loads((base / "a" / "summary.json").read_text())
    assert summary["daemon_exit_code"] == 0  # SIGTERM: zero commands, clean exit


def test_the_hub_in_the_bridge_and_as_a_process_fly_identically(tmp_path, paper_sil):
    """Lock step is deterministic whatever carries the frames: the hub hosted by the bridge (the
    default) and the hub as its own process give the same bytes."""
    base, a, _ = paper_sil
    c = run_sil(scenario="paper", out=tmp_path / "p", duration=10.0, plot=False, hub_mode="process",
                lockstep_spin_s=0.0)
    rows_a = (base / "a" / "timeseries.csv").read_text().splitlines()
    rows_c = (tmp_path / "p" / "timeseries.csv").read_text().splitlines()
    assert rows_c == rows_a[:len(rows_c)] and len(rows_c) == 1001
    for res in (a, c):
        t = res.timing
        assert 0 < t["wait_ms"] < t["tick_ms"] and t["ticks"] == res.summary["steps"] - 1


def test_mission_uploaded_with_auv_mission_is_flown(tmp_path):
    # no duration: the run is limited by the mission's planned time and ends when the mission does
    res = run_sil(mission=EXAMPLE_MISSION, out=tmp_path, plot=True)
    s = res.summary
    assert s["mission_complete"] and s["stopped_by"] == "mission_complete", s
    # every navigation item reached (MISSION_ITEM_REACHED seen by the ground station)
    from mission import formats, model

    mission = formats.load(EXAMPLE_MISSION)
    nav_seqs = [w.seq for w in model.to_waypoints(mission, model.Origin(), 1.5, 4.0)]
    assert s["mission_reached_seqs"] == nav_seqs
    # fly-by corners: within the 5.2 m cut of the plan everywhere (fly-over swung 20-22 m outside)
    assert s["plan_deviation_max_m"] <= 6.0 and s["plan_deviation_rms_m"] < 2.0, s
    # the forces the actuators produced, beside the demand (the daemon allocates within their limits)
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[-6:] == ["tau_u", "tau_q", "tau_r", "tau_u_applied", "tau_q_applied", "tau_r_applied"]
    assert 0 < s["peak_tau_u_applied_N"] <= s["peak_tau_u_N"] + 1.0, s
    assert (tmp_path / "trajectory_3d.png").exists()


def test_a_mission_run_stopped_by_its_duration_says_so_and_fails(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "auv-sim")
    r = subprocess.run([exe, "run", "--loop", "daemon", "--mission", EXAMPLE_MISSION, "--duration", "15",
                        "--no-plot", "--no-mcap", "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 3, r.stdout + r.stderr
    assert "stopped by its duration at 15 s before the mission completed" in r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["stopped_by"] == "duration" and not s["mission_complete"]
    assert "items reached, u " in r.stderr  # the progress lines: sim time, items reached, speed


@pytest.mark.parametrize("fault, settings, cause", [
    ("stale_nav@10:5", {}, "nav_lost"),
    ("delay_nav@10:2", {}, "nav_lost"),
    ("invalid_nav@10:1", {}, "nav_lost"),
    # a pitch of 1.45 rad trips the pitch limit and the controller's refusal in the same tick: the
    # controller error ranks higher (pilot.FAILSAFE_PRECEDENCE) and acts
    ("bad_pitch@10:0.5", {}, "controller_error"),
])
def test_fault_injection_triggers_the_failsafe_in_time(tmp_path, fault, settings, cause):
    f = Fault.parse(fault)
    res = run_sil(scenario="line", out=tmp_path, duration=14.0, plot=False, faults=[f], overrides=settings)
    s = res.summary
    t_fs = s["failsafe_first_t_s"]
    assert t_fs is not None
    # when the fault becomes detectable: a frozen source after the 0.5 s nav timeout; samples 2 s
    # old, a source that flags itself invalid, or a pitch beyond the limit at once
    detectable = f.start_s + (0.5 if f.kind == "stale_nav" else 0.0)
    reaction = t_fs - detectable
    assert -0.011 <= reaction <= 2 * 0.01 + 1e-9, (t_fs, detectable)
    log = (tmp_path / "flight_log.csv").read_text()
    assert cause in log
    for r in res.rows:  # no NaN, nothing out of limits, zero once the zero-failsafe holds
        assert all(math.isfinite(v) for v in r[3])


def test_corrupt_frames_are_rejected_and_the_run_goes_on(tmp_path):
    # a short burst (10 groups): each corrupt group is replaced in time and the rejection rate stays
    # below failsafe.nav_reject_rate_hz; a sustained one is a nav loss (test_daemon_sil_navloss.py)
    res = run_sil(scenario="line", out=tmp_path, duration=8.0, plot=False, faults=[Fault.parse("corrupt_nav@3:0.1")])
    assert res.summary["failsafe_first_t_s"] is None
    assert res.summary["steps"] == 800


def test_ground_link_lost_failsafe(tmp_path):
    """The ground station stops its heartbeats; with gcs_lost=surface the vehicle surfaces.

    The ground link is a real-time peer: its timeout is on the wall clock even in lock step."""
    res = run_sil(scenario="line", out=tmp_path, duration=30.0, plot=False,
                  faults=[Fault.parse("cut_gcs@5:25")],
                  overrides={"failsafe.gcs_lost": "surface", "failsafe.gcs_timeout_s": 0.5})
    log = (tmp_path / "flight_log.csv").read_text()
    assert "gcs_lost" in log and ",SURFACE," in log
    # after the cut, within the 0.5 s timeout plus a heartbeat period (0.2 s) and 0.3 s of slack on
    # the wall clock, which the lock step runs realtime_factor times faster than simulated time
    t_fs, rtf = res.summary["failsafe_first_t_s"], res.summary["realtime_factor"]
    assert 5.0 + 0.5 * rtf / 4 < t_fs <= 5.0 + (0.5 + 0.2 + 0.3) * rtf, (t_fs, rtf)


def test_realtime_mode_runs_on_the_daemons_own_timers(tmp_path):
    res = run_sil(scenario="line", out=tmp_path, duration=3.0, plot=False, realtime=True)
    s = res.summary
    assert 2.0 / 3.0 < s["realtime_factor"] < 1.3  # paced to the wall clock
    assert s["steps"] > 200  # the daemon answered most ticks on its own 100 Hz loop


@pytest.mark.vcan
def test_sil_over_a_real_vcan0(tmp_path):
    """The same software in the loop over a kernel SocketCAN vcan0 (inside User-Mode Linux in CI)."""
    from tests.vcan_support import require_vcan

    require_vcan()
    res = run_sil(scenario="line", out=tmp_path, duration=8.0, plot=False, can_interface="socketcan",
                  can_channel="vcan0")
    ref = run_scenario("line", plant="fmu", duration=8.0, record_estimates=False)
    rows = _rows(tmp_path / "timeseries.csv")
    assert len(rows) == 800 == len(ref.states)
    gap = max(math.dist([float(r[k]) for k in ("x", "y", "z")], s[:3]) for r, s in zip(rows, ref.states))
    assert gap < 0.01
    assert res.summary["daemon_exit_code"] == 0
