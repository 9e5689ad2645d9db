"""``auv-bench pid``: the PID baseline beside the adaptive law on the same runs (docs/pid.md's table).

On the paper vehicle, in-process (python plant), the daemon's allocation and actuator limits on:
the ``paper``, ``line`` and ``depth_step`` scenarios, and ``line`` in a 0.3 m/s cross current,
each flown by the controller the daemon ships (saturated law, current compensation, the
navigation pre-filter, actuator-aware), by the paper's law (``auv-sim run``'s default) and by the
PID baseline: settle times below 1 m and 0.1 m, the steady error (mean over the last 20 %), the
peak demanded force and moments and the share of steps the allocation saturated. Every figure is
computed from the true state.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from autopilot.core.controller import ControllerGains
from autopilot.sim.harness import run_scenario
from autopilot.sim.ocean import Current

from .machine import machine_info, machine_line

#: (label, controller kind, current compensation, gains): the controllers of the table
CONTROLLERS = (("adaptive, as shipped", "saturated", True, {"nav_filter_bw": 4.0}),
               ("adaptive, the paper's", "saturated", False, {}),
               ("PID baseline", "pid", False, {}))
#: (label, scenario, current [m/s] and the direction it flows toward [deg])
RUNS = (("paper", "paper", 0.0, 0.0), ("line", "line", 0.0, 0.0), ("depth_step", "depth_step", 0.0, 0.0),
        ("line, 0.3 m/s cross current", "line", 0.3, 90.0))
FIGURES = ("settle_time_1m_s", "settle_time_0p1m_s", "steady_error_m", "peak_tau_u_N", "peak_tau_q_Nm",
           "peak_tau_r_Nm", "actuator_saturated_fraction")


def run_case(case: tuple) -> dict[str, Any]:
    (run, scenario, speed, direction), (label, kind, compensation, gains) = case
    s = run_scenario(scenario, controller=kind, plant="python", gains=ControllerGains(**gains),
                     current=Current(speed, direction), actuator_limits=True, current_compensation=compensation,
                     record_estimates=False).summary
    return {"run": run, "controller": label, **{k: s[k] for k in FIGURES}}


def cases() -> list[tuple]:
    return [(r, c) for r in RUNS for c in CONTROLLERS]


def _fmt(v) -> str:
    return "never" if v is None else f"{v:.4g}"


def table(rows: list[dict[str, Any]]) -> str:
    head = "| run | controller | <1 m [s] | <0.1 m [s] | steady error [m] | peak tau_u [N] | peak tau_q [N m] " \
           "| peak tau_r [N m] | saturated |"
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(f"| {r['run']} | {r['controller']} | " + " | ".join(_fmt(r[k]) for k in FIGURES) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="auv-bench pid", description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    args = p.parse_args(argv)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(run_case, cases()))
    if args.json:
        json.dump({"machine": machine_info(), "rows": rows}, sys.stdout, indent=2)
        print()
        return 0
    print(machine_line())
    print(table(rows))
    return 0
