"""SIL: the unmodified daemon against the plant FMU, nav lost at depth and a corrupting nav source."""

import math

from autopilot.sim.sil import Fault, run_sil


def test_nav_loss_at_depth_with_the_default_action_brings_the_vehicle_shallower(tmp_path):
    """The paper scenario at depth; the nav source freezes at 50 s for the rest of the run."""
    res = run_sil(scenario="paper", out=tmp_path, duration=110.0, plot=False,
                  faults=[Fault.parse("stale_nav@50:60")])
    t = [r[1] for r in res.rows]
    z = [r[2][2] for r in res.rows]
    theta = [r[2][3] for r in res.rows]
    k_loss = next(i for i, ti in enumerate(t) if ti >= 50.5)  # detectable after FS_NAV_TMO
    assert res.summary["failsafe_first_t_s"] is not None and 50.0 <= res.summary["failsafe_first_t_s"] <= 50.6
    z_loss = z[k_loss]
    assert z_loss > 5.0  # at depth when it happened
    after = z[k_loss:]
    assert max(after) < z_loss + 3.0, (z_loss, max(after))  # never sinks away
    assert after[-1] < z_loss - 1.5, (z_loss, after[-1])    # shallower at the end
    last_40_s = after[-4000::500]
    assert all(b < a for a, b in zip(last_40_s, last_40_s[1:])), last_40_s  # and still climbing
    assert max(abs(v) for v in theta[k_loss:]) < 1.0        # far from the 90 degree singularity
    assert any(r[4] and any(r[3]) for r in res.rows[k_loss:])  # it drives its thrusters to do it


def test_sustained_corrupt_nav_reaches_the_nav_failsafe(tmp_path):
    """Every nav group is followed by a corrupt one from 5 s on: valid groups still arrive on time,
    but the rate of rejected frames says the source is failing."""
    res = run_sil(scenario="line", out=tmp_path, duration=9.0, plot=False, faults=[Fault.parse("corrupt_nav@5:4")])
    t_fs = res.summary["failsafe_first_t_s"]
    assert t_fs is not None and 5.0 <= t_fs <= 5.5, t_fs
    log = (tmp_path / "flight_log.csv").read_text()
    assert "nav_lost" in log
    for r in res.rows:
        assert all(math.isfinite(v) for v in r[3])
