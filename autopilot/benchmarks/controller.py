"""``auv-bench controller``: cost of one saturated controller step on states of the paper run.

The states and references are recorded from a closed-loop paper run (transient included), then
each step is timed on its own with ``perf_counter_ns``; the controller adapts as it would in flight.
Also times the pieces: the controller as the daemon ships it (pre-filter, current compensation,
actuator-aware levels, freeze, steering priority), the compiled law's call alone (``controller_eval``
on arrays, what the Python facade wraps), one virtual-control evaluation through its Python face,
and the ``central`` derivative mode.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from autopilot.core.allocation import default_layout
from autopilot.core.controller import AdaptiveController, ControllerGains
from autopilot.core.law import torque as law
from autopilot.core.params import VehicleParams
from autopilot.core.virtual_controls import VirtualControlGains, virtual_controls, wrap_angle
from autopilot.sim.harness import run_scenario
from autopilot.sim.scenarios import get_scenario

from .machine import machine_info, machine_line, percentile


def _recorded(duration: float):
    sc = get_scenario("paper")
    res = run_scenario(sc, duration=duration, record_estimates=False)
    samples = []
    ref_gen = sc.make_reference()
    for s in res.states:
        samples.append((s, ref_gen.sample()))
        ref_gen.step(0.01)
    return samples


def shipped_controller() -> AdaptiveController:
    """The controller with the daemon's shipped options (autopilot/daemon/default_config.yaml)."""
    return AdaptiveController(VehicleParams(), ControllerGains(nav_filter_bw=4.0), current_compensation=True,
                              actuators=default_layout())


def time_steps(samples, kind="saturated", mode="fast", repeats=3, make=None):
    per_step = []
    for _ in range(repeats):
        ctrl = make() if make else AdaptiveController(VehicleParams(), kind=kind, derivative_mode=mode)
        clock = time.perf_counter_ns
        for s, ref in samples:
            t0 = clock()
            ctrl.step(s, ref, 0.01)
            per_step.append((clock() - t0) / 1000.0)
    return per_step


def time_compiled_call(samples, repeats=3):
    """The compiled ``controller_eval`` alone, on float64 arrays (no facade, no adaptation) [us]."""
    ctrl = AdaptiveController(VehicleParams())
    arrays = [(np.array(s), np.array(ref.sd), np.array(ref.sd_dot)) for s, ref in samples]
    Y, sig, terms, cur, rate = np.empty(22), np.empty(3), np.empty(law.N_TERMS), np.zeros(3), np.zeros(3)
    per_call = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        for s, sd, sdd in arrays:
            t0 = clock()
            law.controller_eval(s, sd, sdd, ctrl.gains_row, ctrl._est, cur, Y, sig, terms, rate)
            per_call.append((clock() - t0) / 1000.0)
    return per_call


def time_virtual(samples, n=20000):
    g = VirtualControlGains(0.8, 0.4, 0.4, 2.0, 2.0)
    args = []
    for s, ref in samples[:: max(1, len(samples) // 200)]:
        sd = ref.sd
        args.append((s[0], s[1], s[2], s[3], s[4], s[6], s[7], *sd, wrap_angle(s[4] - sd[4]), g))
    reps = max(1, n // len(args))
    t0 = time.perf_counter()
    for _ in range(reps):
        for a in args:
            virtual_controls(*a)
    return (time.perf_counter() - t0) / (reps * len(args)) * 1e6


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="auv-bench controller")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration", type=float, default=60.0, help="seconds of the paper run to replay")
    args = p.parse_args(argv)
    samples = _recorded(args.duration)
    fast = time_steps(samples)
    central = time_steps(samples, mode="central", repeats=1)
    unsat = time_steps(samples, kind="unsaturated", repeats=1)
    shipped = time_steps(samples, repeats=1, make=shipped_controller)
    compiled = time_compiled_call(samples)
    virt = time_virtual(samples)
    result = {
        "median_us": percentile(fast, 50), "p99_us": percentile(fast, 99), "steps": len(fast),
        "central_mode_median_us": percentile(central, 50),
        "unsaturated_median_us": percentile(unsat, 50),
        "shipped_median_us": percentile(shipped, 50), "shipped_p99_us": percentile(shipped, 99),
        "compiled_call_median_us": percentile(compiled, 50),
        "virtual_controls_eval_us": virt,
        "machine": machine_info(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(machine_line())
    print(f"{'measurement':<52} {'median us':>10} {'p99 us':>10}")
    print(f"{'saturated step (3 virtual-control evaluations)':<52} {result['median_us']:>10.1f} {result['p99_us']:>10.1f}")
    print(f"{'saturated step, derivative_mode=central (7 evals)':<52} {result['central_mode_median_us']:>10.1f} "
          f"{percentile(central, 99):>10.1f}")
    print(f"{'unsaturated step':<52} {result['unsaturated_median_us']:>10.1f} {percentile(unsat, 99):>10.1f}")
    print(f"{'shipped controller step (pre-filter, current, aware)':<52} {result['shipped_median_us']:>10.1f} "
          f"{result['shipped_p99_us']:>10.1f}")
    print(f"{'compiled controller_eval call alone (no facade)':<52} {result['compiled_call_median_us']:>10.1f} "
          f"{percentile(compiled, 99):>10.1f}")
    print(f"{'one virtual_controls() evaluation via its Python face':<52} {virt:>10.1f}")
    print(f"({len(fast)} timed steps of the paper run, transient included)")
    return 0
