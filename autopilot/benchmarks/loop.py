"""``auv-bench loop``: jitter and overruns of the daemon's fixed-rate loop, with and without CPU load.

The real daemon (``auv-autopilot``, wall clock, 100 Hz) flies the ``line`` scenario in real-time
software in the loop (the plant FMU stepped at the wall-clock rate by the bridge, the loopback CAN
hub between them), so every tick runs the whole chain on realistic states: CAN in, guidance,
controller, allocation, CAN out, MAVLink alongside. The daemon writes its loop statistics at
shutdown (``--stats-out``). The load case adds one busy process per core for the whole run.

The daemon writes its live MCAP log meanwhile (``logging.mcap: auto``); ``mcap_enqueue_us_median``
is what handing one tick to the writer thread costs the tick, measured in the daemon, and
``mcap_micro_us_median`` the same hand-over timed alone (:func:`mcap_micro`, no SIL around it).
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


def mcap_micro(n: int = 20000) -> float:
    """Median cost [us] of building a daemon-shaped tick sample and handing it to a running
    :class:`~autopilot.logs.mcap_live.LiveMcap` (the writer thread drains meanwhile)."""
    import time

    from autopilot.core.controller import true_parameter_vectors
    from autopilot.daemon.config import load_config
    from autopilot.logs.mcap_live import LiveMcap

    from .machine import percentile

    state = tuple(float(k) for k in range(10))
    nominal = load_config().vehicle
    est = (nominal, *(list(v) for v in true_parameter_vectors(nominal)))
    with tempfile.TemporaryDirectory() as tmp:
        log = LiveMcap(Path(tmp) / "micro.mcap", 5, 0, 0)
        costs = []
        for i in range(n):
            start = time.perf_counter()
            log.put((0.01 * i, i, "MISSION", True, None, 0, state, state, (1.0, 2.0, 3.0), (1.0,) * 5, (),
                     (est[0], est[1], est[2], est[3]), (), 1e-4, 1e-5, 1e-6, 0))
            costs.append(time.perf_counter() - start)
            if i % 10 == 0:
                time.sleep(0.001)  # ticks leave the writer thread room, as the daemon's loop does
        log.close()
    return percentile(costs, 50) * 1e6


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
                                          "exec_p50_ms", "exec_max_ms", "mcap_enqueue_us_median", "mcap_dropped")}
    result["mcap_micro_us_median"] = mcap_micro()
    if args.json:
        print(json.dumps(result))
        return 0
    print(machine_line())
    prio = f"SCHED_FIFO {args.realtime_priority}" if args.realtime_priority else "default scheduling"
    print(f"daemon loop at {args.rate:.0f} Hz, {args.duration:.0f} s per case, flying 'line' in real-time SIL, {prio}")
    print(f"{'case':<10} {'jitter p50 ms':>14} {'p99 ms':>8} {'max ms':>8} {'overruns':>9} {'ticks':>7} {'exec p50 ms':>12}"
          f" {'MCAP us p50':>12} {'dropped':>8}")
    for name in ("no_load", "load"):
        r = result[name]
        print(f"{name:<10} {r['jitter_p50_ms']:>14.3f} {r['jitter_p99_ms']:>8.3f} {r['jitter_max_ms']:>8.3f} "
              f"{r['overruns']:>9d} {r['ticks']:>7d} {r['exec_p50_ms']:>12.3f}"
              f" {r['mcap_enqueue_us_median']:>12.2f} {r['mcap_dropped']:>8d}")
    print(f"MCAP hand-over alone (micro-benchmark): {result['mcap_micro_us_median']:.2f} us median")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
