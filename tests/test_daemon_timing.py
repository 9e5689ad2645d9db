"""Absolute-deadline scheduling: no drift, overruns detected and missed deadlines skipped."""

import time

from autopilot.daemon.timing import DeadlineScheduler, LoopStats, apply_realtime_settings


def test_deadlines_do_not_drift_and_overruns_are_counted():
    period = 0.01
    sched = DeadlineScheduler(period)
    stats = LoopStats()
    starts = []
    for k in range(40):
        deadline, jitter = sched.wait()
        starts.append(deadline)
        if k in (10, 25):
            time.sleep(0.025)  # a tick that takes 2.5 periods
        overrun = sched.finish()
        stats.record(jitter, 0.0, overrun)
        assert overrun == (k in (10, 25))
    assert stats.overruns == 2
    assert sched.skipped == 4  # two deadlines skipped after each long tick, not run in a burst
    # every deadline is on the t0 + k * period grid, whatever happened before it
    for d in starts:
        k = (d - sched.t0) / period
        assert abs(k - round(k)) < 1e-6
    assert round((starts[-1] - sched.t0) / period) == 39 + 4  # 40 ticks plus the 4 skipped deadlines


def test_realtime_settings_refused_gracefully():
    # (SCHED_FIFO itself is not tried here: as root it would be granted to the test process.)
    problems = apply_realtime_settings(None, (4095,))
    assert len(problems) == 1 and "cpu_affinity [4095] refused" in problems[0]  # no such CPU: reported
