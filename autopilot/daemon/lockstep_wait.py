"""How a lock-step peer (the daemon, or the SIL bridge) waits for the other side: spin or block.

Spinning (polling without sleeping) for up to ``loop.lockstep_spin_s`` saves the tens of
microseconds a wake-up from ``select`` costs on a virtual machine, but only when each side has a
CPU of its own. When the CPUs are contended (a second SIL, a campaign's workers), a spinning peer
takes the CPU the other side needs to answer, and a lock-step run measured at 28-32x real time
alone fell to about 1-3x beside two busy processes. :class:`AdaptiveSpin` keeps spinning only
while spinning pays: the answer came inside the spin window, and the spinner had the CPU for that
time (its thread's CPU time kept up with the wall clock). Otherwise it blocks for the next
``backoff`` waits, doubling up to :data:`MAX_BACKOFF` while spinning keeps failing, and probes again.

Pure: the caller measures the wait and reports it; the policy decides only how the next wait is
done, never what either side computes, so a lock-step run stays deterministic.
"""

from __future__ import annotations

#: The most waits a failing spin is skipped for (each a lock-step tick: 256 ticks are 2.56 s of
#: simulated time at 100 Hz, a fraction of a second of wall time): one probe of at most
#: ``spin_s`` per that many ticks is what spinning costs a contended machine.
MAX_BACKOFF = 256

#: A spin counts as run on its own CPU when the spinner's CPU time over it is at least this share
#: of the wall time; below, the scheduler took the CPU away meanwhile (contention).
MIN_CPU_SHARE = 0.7


class AdaptiveSpin:
    """Per wait: :meth:`spin_s` (how long to poll before blocking [s]), then :meth:`record`."""

    def __init__(self, max_spin_s: float):
        self.max_spin_s = max(float(max_spin_s), 0.0)
        self._skip = 0
        self._backoff = 1
        self._spinning = False
        self.spun = 0  #: waits that spun
        self.blocked = 0  #: waits that blocked at once (backed off)

    def spin_s(self) -> float:
        """How long the coming wait may poll without sleeping [s] (0: block at once)."""
        if self.max_spin_s <= 0.0:
            self._spinning = False
            return 0.0
        if self._skip > 0:
            self._skip -= 1
            self._spinning = False
            self.blocked += 1
            return 0.0
        self._spinning = True
        self.spun += 1
        return self.max_spin_s

    def record(self, wait_s: float, cpu_s: float, answered: bool = True) -> None:
        """The wait just done: its wall time [s], this thread's CPU time over it [s], and whether the
        answer came (False: timed out). Only a wait that spun changes the policy."""
        if not self._spinning:
            return
        paid = answered and wait_s <= self.max_spin_s and cpu_s >= MIN_CPU_SHARE * wait_s
        if paid:
            self._backoff = 1
            return
        self._skip = self._backoff
        self._backoff = min(2 * self._backoff, MAX_BACKOFF)

    def summary(self) -> dict[str, int]:
        return {"spun": self.spun, "blocked": self.blocked}
