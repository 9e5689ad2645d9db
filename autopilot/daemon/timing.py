"""Fixed-rate scheduling on absolute deadlines, loop statistics, real-time scheduling settings.

Deadline ``k`` is ``t0 + k * period``: a late tick does not push the next ones back, so the loop
does not drift. A tick that ends after the next deadline is an *overrun*; deadlines that were
missed entirely are skipped (counted as overruns) rather than run in a burst. *Jitter* is how late
a tick starts against its deadline.
"""

from __future__ import annotations

import os
import time
from collections import deque

from autopilot.stats import percentile


class LoopStats:
    """Jitter and execution time of the last ``window`` ticks [s], overrun count since start."""

    def __init__(self, window: int = 6000):
        self.jitter_s: deque[float] = deque(maxlen=window)
        self.exec_s: deque[float] = deque(maxlen=window)
        self.overruns = 0
        self.ticks = 0
        self.exec_max_s = 0.0

    def record(self, jitter_s: float, exec_s: float, overrun: bool) -> None:
        self.ticks += 1
        self.jitter_s.append(jitter_s)
        self.exec_s.append(exec_s)
        self.exec_max_s = max(self.exec_max_s, exec_s)
        if overrun:
            self.overruns += 1

    def summary_ms(self) -> dict[str, float | int]:
        j = list(self.jitter_s)
        return {
            "ticks": self.ticks, "overruns": self.overruns,
            "jitter_p50_ms": percentile(j, 50) * 1e3 if j else 0.0,
            "jitter_p99_ms": percentile(j, 99) * 1e3 if j else 0.0,
            "jitter_max_ms": max(j) * 1e3 if j else 0.0,
            "exec_p50_ms": percentile(self.exec_s, 50) * 1e3 if self.exec_s else 0.0,
            "exec_max_ms": self.exec_max_s * 1e3,
        }


class DeadlineScheduler:
    """Wakes at ``t0 + k * period`` on the monotonic clock.

    ``wait()`` sleeps until the next deadline (coarse ``sleep`` to ``spin_s`` before it, then a
    short spin, which keeps the wake-up jitter well below a millisecond on a loaded machine) and
    returns ``(deadline, jitter_s)``. ``finish(exec_end)`` reports whether the tick overran.
    """

    def __init__(self, period_s: float, spin_s: float = 0.0004, clock=time.monotonic):
        self.period = float(period_s)
        self.spin_s = spin_s
        self.clock = clock
        self.t0 = clock()
        self.k = 0
        self.skipped = 0

    @property
    def next_deadline(self) -> float:
        return self.t0 + self.k * self.period

    def wait(self) -> tuple[float, float]:
        deadline = self.next_deadline
        while True:
            remaining = deadline - self.clock()
            if remaining <= 0:
                break
            if remaining > self.spin_s:
                time.sleep(remaining - self.spin_s)
        now = self.clock()
        return deadline, now - deadline

    def finish(self) -> bool:
        """Advance to the next deadline; True if this tick ran past it (missed ones are skipped)."""
        self.k += 1
        now = self.clock()
        if now <= self.next_deadline:
            return False
        # every deadline already in the past was missed: resume at the first one still ahead
        missed = int((now - self.next_deadline) / self.period) + 1
        self.k += missed
        self.skipped += missed
        return True


def describe_overrun(jitter_s: float, exec_s: float, period_s: float) -> str:
    """The overrun log line: how late the tick woke (scheduling) and how long it computed, and which
    of the two made it miss the next deadline, so a slow wake-up is not mistaken for slow control."""
    cause = "late wake-up (scheduling)" if jitter_s > exec_s else "compute"
    return (f"loop overrun: woke {jitter_s * 1e3:.2f} ms late, computed {exec_s * 1e3:.2f} ms "
            f"(period {period_s * 1e3:.2f} ms): mostly {cause}")


def apply_realtime_settings(priority: int | None, cpus: tuple[int, ...] | None) -> list[str]:
    """Try SCHED_FIFO ``priority`` and CPU affinity ``cpus``; returns what could not be applied.

    Refusals (no CAP_SYS_NICE, a CPU that does not exist) are reported, never raised: the loop runs
    with the default scheduling instead.
    """
    problems = []
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
        except (OSError, AttributeError, ValueError) as exc:
            problems.append(f"cpu_affinity {list(cpus)} refused: {exc}")
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            problems.append(f"realtime_priority {priority} refused: {exc}")
    return problems
