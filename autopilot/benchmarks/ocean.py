"""``auv-bench ocean``: the controller in a real ocean (issue 11's tables), in-process, python plant.

Four tables, each run side by side with the option off and on:

The world is the vehicle as it is (the daemon's allocation and actuator limits, actuator-aware
controller) unless a table says otherwise.

* ``current``: a constant 0.3 m/s current from 4 (``--full``: 8) directions on ``line``, ``helix``
  and ``paper``, current compensation off, on with the integral law, and on as the daemon ships it
  (the pre-filter's kinematic current): ``steady_error_m`` (mean position error over the last 20 %
  of the run) and the largest current estimate;
* ``settle``: no current, compensation off and on (those variants and two more): the paper's settle times;
* ``limits``: estimates starting at 2.0x on ``paper`` and ``line``: unlimited actuators, then the
  daemon's allocation and limits with the actuator-aware controller: time to 0.1 m, peak demand and
  peak force produced against the capacity;
* ``noise``: ``--nav-noise default`` on ``line`` and ``paper`` with compensation on, without the
  navigation pre-filter, with it, as the daemon ships, and with the 10 ms latency compensated
  (position rms over the second half, command rms change against the noise-free run), and a long
  ``line`` run (600 s; ``--full``: 30 min) without the filter, with it, as the daemon with the
  latency, and that with the dead zone: how close any estimate comes to its projection bound.

Every tracking figure is computed from the true state. Runs go to ``--jobs`` worker processes
(default: the CPU count). ``--out DIR`` also writes the long runs' estimate traces (CSV and PNG).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from math import sqrt
from pathlib import Path
from typing import Any

from autopilot.core.allocation import default_layout
from autopilot.core.controller import ControllerGains
from autopilot.sim.harness import position_errors, run_scenario
from autopilot.sim.navigation_errors import from_choice
from autopilot.sim.ocean import Current

from .machine import machine_info, machine_line

SECTIONS = ("current", "settle", "limits", "noise")
#: The navigation pre-filter bandwidth the noise table flies with (and compares against none), with
#: the integral part of the current estimate at the gain of the unfiltered law.
FILTER = {"nav_filter_bw": 4.0, "current_gain_filtered": 0.05}
#: What the daemon ships (autopilot/daemon/default_config.yaml): the pre-filter's kinematic current
#: estimate, no integral part (current_gain_filtered 0).
DAEMON = {"nav_filter_bw": 4.0, "current_gain_filtered": 0.0}
#: The latency of ``--nav-noise default`` (10 ms), told to the controller.
LATENCY = {"nav_latency_s": 0.01}
#: The robust modification the long noise run compares against none.
ROBUST = {"adapt_deadzone": 0.01}


@dataclass(frozen=True)
class Case:
    """One run: a scenario and the world/controller options (all picklable)."""

    section: str
    label: str
    scenario: str
    current_mps: float = 0.0
    direction_deg: float = 0.0
    compensation: bool = False
    estimate_factor: float | None = None
    actuator_limits: bool = False
    nav_noise: str = "off"
    duration_s: float | None = None
    gains: dict[str, float] = field(default_factory=dict)
    traces: bool = False  #: keep the estimate traces (long runs)


def run_case(case: Case) -> dict[str, Any]:
    t0 = time.perf_counter()
    res = run_scenario(
        case.scenario, plant="python", duration=case.duration_s, estimate_factor=case.estimate_factor,
        gains=ControllerGains(**case.gains), record_estimates=True,
        current=Current(case.current_mps, case.direction_deg), actuator_limits=case.actuator_limits,
        actuator_aware=case.actuator_limits, nav_errors=from_choice(case.nav_noise, 1),
        current_compensation=case.compensation,
    )
    s = res.summary
    err = position_errors(res)
    half = err[len(err) // 2:]
    ratios = [r for row in res.ratios for r in row]
    g = ControllerGains(**case.gains)
    out = {
        "case": case, "wall_s": time.perf_counter() - t0,
        "settle_1m_s": s["settle_time_1m_s"], "settle_0p1m_s": s["settle_time_0p1m_s"],
        "steady_error_m": s["steady_error_m"], "final_error_m": s["final_position_error_m"],
        "rms_second_half_m": sqrt(sum(e * e for e in half) / len(half)),
        "command_rms_change": s["command_rms_change"],
        "peak_demand": [max(abs(t[i]) for t in res.taus) for i in range(3)],
        "peak_applied": [max(abs(t[i]) for t in res.applied) for i in range(3)],
        "saturated_steps": res.saturated_steps, "frozen_steps": s.get("adaptation_frozen_steps", 0),
        "current_estimate_max_mps": s.get("current_estimate_max_mps", 0.0),
        "current_estimate_ned_mps": s.get("current_estimate_ned_mps"),
        "ratio_min": min(ratios), "ratio_max": max(ratios),
        # closest approach of any estimate to its projection box, as a fraction of the box's bound
        "bound_margin": min(min(r - g.box_lo, g.box_hi - r) for r in ratios),
    }
    if case.traces:
        out["t"] = res.t[::100]
        out["ratios"] = res.ratios[::100]
    return out


#: The compensation variants of the current and settle tables: (tag, compensation, gains).
COMPENSATION = (("off", False, {}), ("integral", True, {}), ("daemon", True, DAEMON))


def current_cases(full: bool) -> list[Case]:
    directions = range(0, 360, 45) if full else range(0, 360, 90)
    return [Case("current", f"{sc} {d:3d} deg {tag}", sc, 0.3, float(d), comp, actuator_limits=True, gains=dict(g))
            for sc in ("line", "helix", "paper") for d in directions for tag, comp, g in COMPENSATION]


def settle_cases() -> list[Case]:
    variants = COMPENSATION + (("integral + filter", True, FILTER),
                              ("filter, gain 0.01", True, FILTER | {"current_gain_filtered": 0.01}))
    return [Case("settle", tag, "paper", compensation=comp, actuator_limits=True, gains=dict(g))
            for tag, comp, g in variants]


def limits_cases() -> list[Case]:
    return [Case("limits", f"{sc} 2.0x {'limited' if lim else 'unlimited'}", sc, estimate_factor=2.0,
                 actuator_limits=lim) for sc in ("paper", "line") for lim in (False, True)]


def noise_cases(full: bool) -> list[Case]:
    cases = []
    for sc in ("line", "paper"):
        variants = (("off", DAEMON, "daemon"), ("default", {}, "no filter"), ("default", FILTER, "filter"),
                    ("default", DAEMON, "daemon"), ("default", DAEMON | LATENCY, "daemon + latency"))
        for noise, gains, tag in variants:
            cases.append(Case("noise", f"{sc} noise {noise}, {tag}", sc, nav_noise=noise, actuator_limits=True,
                              compensation=True, gains=dict(gains)))
    long_s = 1800.0 if full else 600.0
    for gains, tag in (({}, "no filter, plain"), (FILTER, "filter, plain"), (DAEMON | LATENCY, "daemon + latency"),
                       (DAEMON | LATENCY | ROBUST, "daemon + latency, dead zone")):
        cases.append(Case("noise", f"line {long_s:.0f} s {tag}", "line", nav_noise="default", actuator_limits=True,
                          compensation=True, duration_s=long_s, gains=dict(gains), traces=True))
    return cases


def build_cases(sections, full: bool) -> list[Case]:
    cases: list[Case] = []
    for sec in sections:
        cases += {"current": lambda: current_cases(full), "settle": settle_cases, "limits": limits_cases,
                  "noise": lambda: noise_cases(full)}[sec]()
    return cases


def run_all(cases: list[Case], jobs: int) -> list[dict[str, Any]]:
    # the long runs first, so that the pool is not left waiting on one of them at the end
    order = sorted(range(len(cases)), key=lambda i: -(cases[i].duration_s or 0.0))
    if jobs <= 1:
        done = {i: run_case(cases[i]) for i in order}
    else:
        with ProcessPoolExecutor(jobs) as pool:
            done = dict(zip(order, pool.map(run_case, [cases[i] for i in order])))
    return [done[i] for i in range(len(cases))]


def _f(v, spec=".3f", none="never") -> str:
    return none if v is None else format(v, spec)


def print_tables(results: list[dict[str, Any]]) -> None:
    by = {}
    for r in results:
        by.setdefault(r["case"].section, []).append(r)
    if "current" in by:
        print("\n0.3 m/s current: compensation off | on with the integral law (filter off, current_gain 0.05) | on as the"
              " daemon ships it (pre-filter's kinematic current): steady_error_m (last 20 %), time below 0.1 m, "
              "max |current estimate|")
        print("| scenario | toward [deg] | off: steady [m] | integral: steady [m] | integral: <0.1 m [s] "
              "| daemon: steady [m] | daemon: <0.1 m [s] | max est int / daemon [m/s] |")
        print("|---|---|---|---|---|---|---|---|")
        rows = by["current"]
        for off, on, dae in zip(rows[::3], rows[1::3], rows[2::3]):
            c = on["case"]
            print(f"| {c.scenario} | {c.direction_deg:.0f} | {off['steady_error_m']:.3f} | {on['steady_error_m']:.4f} "
                  f"| {_f(on['settle_0p1m_s'], '.1f')} | {dae['steady_error_m']:.4f} | {_f(dae['settle_0p1m_s'], '.1f')} "
                  f"| {on['current_estimate_max_mps']:.3f} / {dae['current_estimate_max_mps']:.3f} |")
    if "settle" in by:
        print("\nNo current, paper: settle times with compensation off and on (limits on)")
        print("| compensation | <1 m [s] | <0.1 m [s] | final error [m] | max est [m/s] |")
        print("|---|---|---|---|---|")
        for r in by["settle"]:
            print(f"| {r['case'].label} | {_f(r['settle_1m_s'], '.1f')} "
                  f"| {_f(r['settle_0p1m_s'], '.1f')} | {r['final_error_m']:.4f} | {r['current_estimate_max_mps']:.3f} |")
    if "limits" in by:
        cap = default_layout().capacity()
        print(f"\nEstimates at 2.0x: unlimited vs the daemon's allocation and limits (capacity "
              f"{cap[0]:.0f} N, {cap[1]:.0f} N m, {cap[2]:.0f} N m), actuator-aware controller")
        print("| run | <1 m [s] | <0.1 m [s] | final [m] | peak demand u/q/r | peak produced u/q/r | saturated ticks "
              "| frozen ticks |")
        print("|---|---|---|---|---|---|---|---|")
        for r in by["limits"]:
            print(f"| {r['case'].label} | {_f(r['settle_1m_s'], '.1f')} | {_f(r['settle_0p1m_s'], '.1f')} "
                  f"| {r['final_error_m']:.4f} | {'/'.join(f'{v:.0f}' for v in r['peak_demand'])} "
                  f"| {'/'.join(f'{v:.0f}' for v in r['peak_applied'])} | {r['saturated_steps']} "
                  f"| {r['frozen_steps']} |")
    if "noise" in by:
        print("\nNavigation errors (--nav-noise default), actuator limits on")
        print("| run | rms error, 2nd half [m] | steady [m] | cmd rms change u/q/r | vs noise-free u/q/r "
              "| estimate / nominal | closest to bound | max current est [m/s] |")
        print("|---|---|---|---|---|---|---|---|")
        clean = {r["case"].scenario: r["command_rms_change"] for r in by["noise"] if r["case"].nav_noise == "off"}
        for r in by["noise"]:
            crc = r["command_rms_change"]
            ref = clean.get(r["case"].scenario)
            rel = "/".join(f"{crc[a] / ref[a]:.2f}" for a in ("tau_u", "tau_q", "tau_r")) if ref else "-"
            print(f"| {r['case'].label} | {r['rms_second_half_m']:.4f} | {r['steady_error_m']:.4f} "
                  f"| {crc['tau_u']:.2f}/{crc['tau_q']:.2f}/{crc['tau_r']:.2f} | {rel} "
                  f"| {r['ratio_min']:.2f}-{r['ratio_max']:.2f} | {r['bound_margin']:.3f} "
                  f"| {r['current_estimate_max_mps']:.3f} |")


def write_traces(results: list[dict[str, Any]], out: Path) -> list[Path]:
    """The long runs' 22 estimate ratios against time (CSV, and a PNG when matplotlib is there)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    long_runs = [r for r in results if "ratios" in r]
    for r in long_runs:
        path = out / (r["case"].label.replace(" ", "_") + "_estimates.csv")
        with path.open("w", encoding="utf-8") as fh:
            fh.write("t," + ",".join(f"ratio_{i}" for i in range(len(r["ratios"][0]))) + "\n")
            for t, row in zip(r["t"], r["ratios"]):
                fh.write(f"{t:.2f}," + ",".join(f"{v:.6g}" for v in row) + "\n")
        written.append(path)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return written
    fig, axes = plt.subplots(len(long_runs), 1, figsize=(9, 3.2 * len(long_runs)), sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], long_runs):
        ax.plot(r["t"], r["ratios"], lw=0.8)
        ax.axhline(ControllerGains().box_hi, color="k", ls="--", lw=0.8)
        ax.axhline(ControllerGains().box_lo, color="k", ls="--", lw=0.8)
        ax.set_yscale("log")
        ax.set_ylabel("estimate / nominal")
        ax.set_title(r["case"].label + " (dashed: projection box)")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    png = out / "estimate_traces.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return written + [png]


def _jsonable(r: dict[str, Any]) -> dict[str, Any]:
    d = {k: v for k, v in r.items() if k not in ("t", "ratios")}
    c = r["case"]
    d["case"] = {"section": c.section, "label": c.label, "scenario": c.scenario, "current_mps": c.current_mps,
                 "direction_deg": c.direction_deg, "compensation": c.compensation,
                 "estimate_factor": c.estimate_factor, "actuator_limits": c.actuator_limits,
                 "nav_noise": c.nav_noise, "duration_s": c.duration_s, "gains": c.gains}
    return d


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="auv-bench ocean", description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="8 current directions and the 30-minute noise run")
    ap.add_argument("--section", action="append", choices=SECTIONS, help="run only these tables (repeatable)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: CPU count)")
    ap.add_argument("--out", type=Path, default=None, help="write the long runs' estimate traces here")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    cases = build_cases(args.section or SECTIONS, args.full)
    t0 = time.perf_counter()
    results = run_all(cases, max(1, args.jobs))
    wall = time.perf_counter() - t0
    if args.out is not None:
        for p in write_traces(results, args.out):
            print(f"wrote {p}", file=sys.stderr)
    if args.json:
        print(json.dumps({"machine": machine_info(), "wall_s": wall, "runs": [_jsonable(r) for r in results]},
                         indent=1, default=str))
        return 0
    print(machine_line())
    print(f"{len(cases)} runs in {wall:.0f} s on {args.jobs} worker(s); python plant, 100 Hz, in-process")
    print_tables(results)
    return 0


__all__ = ["Case", "build_cases", "main", "run_case"]
