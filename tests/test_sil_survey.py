"""The SIL survey of issue 12: ``auv-mission survey`` over a 120 m x 75 m polygon, 25 m spacing (3
lines), flown twice (DO_JUMP), by the real daemon against the plant FMU in lock step, no current,
without a duration (the run ends when the mission does): every navigation item reached on both
passes, every survey leg flown over its length, no failsafe, and the cross-track error along the
survey legs in summary.json (rms <= 0.2 m, max <= 1 m). The suite's one SIL survey; the README's
(200 m x 150 m, 6 lines, 3378 s simulated) is the same planner and the same assertions at twice
the length, so the test flies the smaller one."""

import os
import subprocess
import time

import pytest

from autopilot.sim.sil import mission_command, run_sil
from mission import formats
from mission import model as mm

pytestmark = pytest.mark.slow  # long SIL runs: started first (tests/conftest.py)

#: Survey lines and their length along the polygon [m]; the cruise speed [m/s]; the SIL rate [Hz].
LINES, LINE_M, SPEED_MPS, RATE_HZ = 3, 120.0, 1.5, 100.0


def reached_in_tlog(path) -> list[int]:
    """MISSION_ITEM_REACHED seqs in the order the SIL's ground station received them (its .tlog;
    summary.json lists each seq once, so a repeat is seen only here)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    log, out = mavutil.mavlink_connection(str(path)), []
    while (m := log.recv_match(type="MISSION_ITEM_REACHED")) is not None:
        out.append(m.seq)
    return out


@pytest.mark.timeout(3600)
def test_survey_repeated_twice_flown_to_the_end_on_its_lines(tmp_path):
    path = tmp_path / "survey.yaml"
    out = subprocess.run(mission_command() + ["survey", "--polygon", "0,0 120,0 120,75 0,75", "--spacing", "25",
                                              "--depth", "5", "--repeat", "2", "-o", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    mission = formats.load(path)
    t0 = time.monotonic()
    # no plots and no live MCAP log (the daemon's default, ``auto``): this is the suite's longest test
    res = run_sil(mission=path, out=tmp_path / "run", rate_hz=RATE_HZ, plot=False,
                  overrides={"logging.mcap": None})
    s = res.summary
    print(f"survey: rms {s['survey_cross_track_rms_m']:.3f} m, max {s['survey_cross_track_max_m']:.3f} m, "
          f"{s['survey_samples']} samples, {res.rows[-1][1]:.0f} s simulated, "
          f"wall {time.monotonic() - t0:.0f} s (run_sil)")
    assert s["mission_complete"] and s["stopped_by"] == "mission_complete", s
    nav = [i for i, it in enumerate(mission.items) if it.command in mm.NAV_COMMANDS]
    reached = reached_in_tlog(tmp_path / "run" / "mavlink.tlog")
    assert reached == nav + nav, [i for i in nav if reached.count(i) != 2]  # every nav item, in order, twice
    assert s["survey_legs"] == LINES
    # every leg over (nearly) its whole length on both passes: a leg cut short has fewer samples
    full = 2 * LINES * LINE_M / SPEED_MPS * RATE_HZ
    assert s["survey_samples"] > 0.85 * full, (s["survey_samples"], full)
    assert s["survey_cross_track_rms_m"] <= 0.2, s
    assert s["survey_cross_track_max_m"] <= 1.0, s
    assert s["failsafe_first_t_s"] is None, s  # flown without a failsafe
