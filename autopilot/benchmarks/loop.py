"""``auv-bench loop``: jitter and overruns of the daemon's fixed-rate loop, with and without CPU load.

The real daemon (``auv-autopilot``, wall clock) runs as its own process on the loopback CAN hub; this
process publishes nav frames at the loop rate and arms the vehicle over MAVLink, so every tick runs
the whole chain (guidance, controller, allocation, CAN out). The daemon writes its loop statistics
at shutdown (``--stats-out``). The load case adds one busy process per core.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from .machine import machine_info, machine_line


def _burn(stop) -> None:
    x = 0
    while not stop.is_set():
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def run_case(duration_s: float, rate_hz: float, load: bool) -> dict:
    from autopilot.links.can.hub import start_hub_process
    from autopilot.links.can.vehicle import CanNavPublisher
    from autopilot.sim.sil import daemon_command, free_udp_port
    from mission.client import MissionClient

    stop = mp.Event()
    burners = [mp.Process(target=_burn, args=(stop,), daemon=True) for _ in range(os.cpu_count() or 1)] if load else []
    with tempfile.TemporaryDirectory() as tmp, start_hub_process() as hub:
        tmp = Path(tmp)
        port = free_udp_port()
        cfg = {"loop": {"rate_hz": rate_hz}, "mavlink": {"connect": f"udpin:127.0.0.1:{port}"},
               "can": hub.bus_config(), "state_dir": str(tmp / "state")}
        (tmp / "c.yaml").write_text(yaml.safe_dump(cfg))
        stats_path = tmp / "loop.json"
        prefix = os.environ.get("AUV_BENCH_DAEMON_PREFIX", "").split()
        proc = subprocess.Popen(prefix + daemon_command() + ["--config", str(tmp / "c.yaml"), "--stats-out", str(stats_path),
                                                    "--log-level", "WARNING"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        pub = CanNavPublisher(hub.bus_config())
        running = threading.Event()
        running.set()

        def publish():
            k, t0 = 0, time.monotonic()
            while running.is_set():
                pub.send_nav(k, k / rate_hz, (0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
                k += 1
                time.sleep(max(0.0, t0 + k / rate_hz - time.monotonic()))

        th = threading.Thread(target=publish, daemon=True)
        th.start()
        try:
            time.sleep(2.0)
            with MissionClient(f"udpout:127.0.0.1:{port}") as client:
                client.arm(True)
            for b in burners:
                b.start()
            time.sleep(duration_s)
        finally:
            stop.set()
            for b in burners:
                b.join(2)
            running.clear()
            th.join(2)
            proc.send_signal(signal.SIGTERM)
            proc.wait(15)
            pub.close()
        return json.loads(stats_path.read_text())


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="auv-bench loop")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration", type=float, default=60.0, help="seconds per case")
    p.add_argument("--rate", type=float, default=100.0, help="loop rate [Hz]")
    args = p.parse_args(argv)
    result = {"rate_hz": args.rate, "duration_s": args.duration, "machine": machine_info()}
    for name, load in (("no_load", False), ("load", True)):
        s = run_case(args.duration, args.rate, load)
        result[name] = {k: s[k] for k in ("jitter_p50_ms", "jitter_p99_ms", "jitter_max_ms", "overruns", "ticks",
                                          "exec_p50_ms", "exec_max_ms")}
    if args.json:
        print(json.dumps(result))
        return 0
    print(machine_line())
    print(f"daemon loop at {args.rate:.0f} Hz for {args.duration:.0f} s per case (armed, full control chain)")
    print(f"{'case':<10} {'jitter p50 ms':>14} {'p99 ms':>8} {'max ms':>8} {'overruns':>9} {'ticks':>7} {'exec p50 ms':>12}")
    for name in ("no_load", "load"):
        r = result[name]
        print(f"{name:<10} {r['jitter_p50_ms']:>14.3f} {r['jitter_p99_ms']:>8.3f} {r['jitter_max_ms']:>8.3f} "
              f"{r['overruns']:>9d} {r['ticks']:>7d} {r['exec_p50_ms']:>12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
