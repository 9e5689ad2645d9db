"""Absolute-deadline scheduling: no drift, overruns detected and missed deadlines skipped."""

import time

from autopilot.daemon.timing import DeadlineScheduler, LoopStats, apply_realtime_settings


class SteppedClock:
    """A monotonic clock that moves only when slept on (and by 1 us per reading, as a spin does): the
    exact overrun and skip counts below do not depend on how loaded the machine is (with real sleeps
    the test failed 2 of 11 runs under load)."""

    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        self.t += 1e-6
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(0.0, seconds)


def test_deadlines_do_not_drift_and_overruns_are_counted(monkeypatch):
    period = 0.01
    clock = SteppedClock()
    monkeypatch.setattr(time, "sleep", clock.sleep)  # the scheduler's coarse sleep, on the same clock
    sched = DeadlineScheduler(period, clock=clock)
    stats = LoopStats()
    starts = []
    for k in range(40):
        deadline, jitter = sched.wait()
        starts.append(deadline)
        assert 0.0 <= jitter < 1e-4  # woken at its deadline (within the spin's readings)
        if k in (10, 25):
            clock.sleep(0.025)  # a tick that takes 2.5 periods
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
