"""``auv-bench loop``: jitter and overruns of the daemon's fixed-rate loop, with and without CPU load.

The real daemon (``auv-autopilot``, wall clock, 100 Hz) flies the ``line`` scenario in real-time
software in the loop (the plant FMU stepped at the wall-clock rate by the bridge, the loopback CAN
hub between them), so every tick runs the whole chain on realistic states: CAN in, guidance,
controller, allocation, CAN out, MAVLink alongside. The daemon writes its loop statistics at
shutdown (``--stats-out``). The load case adds one busy process per core for the whole run.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
from pathlib import Path

from .machine import machine_info, machine_line


def _burn(stop) -> None:
    x = 0
    while not stop.is_set():
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def run_case(duration_s: float, rate_hz: float, load: bool, priority: int | None = None) -> dict:
    from autopilot.sim.sil import run_sil

    stop = mp.Event()
    burners = [mp.Process(target=_burn, args=(stop,), daemon=True) for _ in range(os.cpu_count() or 1)] if load else []
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "loop.json"
        for b in burners:
            b.start()
        try:
            run_sil(scenario="line", out=Path(tmp) / "run", rate_hz=rate_hz, duration=duration_s, realtime=True,
                    plot=False, daemon_args=("--stats-out", str(stats), "--log-level", "WARNING"),
                    overrides={"loop.realtime_priority": priority} if priority else None)
        finally:
            stop.set()
            for b in burners:
                b.join(2)
        return json.loads(stats.read_text())


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="auv-bench loop")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration", type=float, default=60.0, help="seconds per case")
    p.add_argument("--rate", type=float, default=100.0, help="loop rate [Hz]")
    p.add_argument("--realtime-priority", type=int, default=None,
                   help="run the daemon's loop with SCHED_FIFO at this priority (loop.realtime_priority)")
    args = p.parse_args(argv)
    result = {"rate_hz": args.rate, "duration_s": args.duration, "realtime_priority": args.realtime_priority,
              "machine": machine_info()}
    for name, load in (("no_load", False), ("load", True)):
        s = run_case(args.duration, args.rate, load, args.realtime_priority)
        result[name] = {k: s[k] for k in ("jitter_p50_ms", "jitter_p99_ms", "jitter_max_ms", "overruns", "ticks",
                                          "exec_p50_ms", "exec_max_ms")}
    if args.json:
        print(json.dumps(result))
        return 0
    print(machine_line())
    prio = f"SCHED_FIFO {args.realtime_priority}" if args.realtime_priority else "default scheduling"
    print(f"daemon loop at {args.rate:.0f} Hz, {args.duration:.0f} s per case, flying 'line' in real-time SIL, {prio}")
    print(f"{'case':<10} {'jitter p50 ms':>14} {'p99 ms':>8} {'max ms':>8} {'overruns':>9} {'ticks':>7} {'exec p50 ms':>12}")
    for name in ("no_load", "load"):
        r = result[name]
        print(f"{name:<10} {r['jitter_p50_ms']:>14.3f} {r['jitter_p99_ms']:>8.3f} {r['jitter_max_ms']:>8.3f} "
              f"{r['overruns']:>9d} {r['ticks']:>7d} {r['exec_p50_ms']:>12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
