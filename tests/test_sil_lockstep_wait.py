"""The lock-step wait spins only while spinning pays, and blocks on contended CPUs (issue 10 part 7)."""

from __future__ import annotations

import json

from autopilot.daemon.lockstep_wait import MAX_BACKOFF, AdaptiveSpin

SPIN_S = 0.002


def test_spins_while_the_answer_comes_inside_the_window_on_its_own_cpu():
    w = AdaptiveSpin(SPIN_S)
    for _ in range(100):
        assert w.spin_s() == SPIN_S
        w.record(wait_s=0.0004, cpu_s=0.0004)
    assert w.summary() == {"spun": 100, "blocked": 0}


def test_backs_off_exponentially_while_spinning_fails_and_probes_again():
    w = AdaptiveSpin(SPIN_S)
    pattern = []
    for _ in range(600):
        s = w.spin_s()
        pattern.append(s)
        if s:  # every probe fails: the answer came late (the other side had no CPU)
            w.record(wait_s=0.005, cpu_s=0.002)
    probes = [i for i, s in enumerate(pattern) if s]
    gaps = [b - a - 1 for a, b in zip(probes, probes[1:])]
    assert gaps[:6] == [1, 2, 4, 8, 16, 32] and max(gaps) == MAX_BACKOFF
    assert w.summary()["blocked"] > 0.95 * 600


def test_a_spin_that_lost_its_cpu_counts_as_contended_even_when_answered_in_time():
    w = AdaptiveSpin(SPIN_S)
    w.spin_s()
    w.record(wait_s=0.0015, cpu_s=0.0003)  # descheduled for most of the spin
    assert w.spin_s() == 0.0
    assert w.spin_s() == SPIN_S  # probe after one blocked wait
    w.record(wait_s=0.0003, cpu_s=0.0003)  # pays again: spinning resumes at once
    assert all(w.spin_s() == SPIN_S for _ in range(10))


def test_a_timeout_is_a_failed_spin_and_zero_budget_never_spins():
    w = AdaptiveSpin(SPIN_S)
    w.spin_s()
    w.record(wait_s=0.0001, cpu_s=0.0001, answered=False)
    assert w.spin_s() == 0.0
    off = AdaptiveSpin(0.0)
    assert all(off.spin_s() == 0.0 for _ in range(5))


def test_sil_bench_pair_row(capsys):
    """Two SIL runs at once: a row of its own and the ratio to one alone (speed is the benchmark's)."""
    from autopilot.benchmarks import sil as bench

    assert bench.main(["--json", "--duration", "2", "--repeat", "1", "--setups", "bridge,bridge-pair"]) == 0
    out = json.loads(capsys.readouterr().out)
    pair = out["setups"]["bridge-pair"]
    assert pair["realtime_factor"] > 0 and 0 < pair["wait_ms"] < pair["tick_ms"]
    assert all(0.0 <= r["spun_fraction"] <= 1.0 for r in out["setups"].values())
    assert out["pair_ratio"] == pair["realtime_factor"] / out["setups"]["bridge"]["realtime_factor"]
