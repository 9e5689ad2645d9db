"""Mission protocol throughput over UDP loopback: ``auv-bench mavlink [--json] [--repeats N]``.

A vehicle server runs in its own process (``python -m autopilot.links.mavlink``, as the daemon would
serve it); the ground side is :class:`mission.client.MissionClient`. For 100 and 1000 NAV_WAYPOINT items
it times a full upload (MISSION_COUNT .. MISSION_ACK) and a full download (MISSION_REQUEST_LIST ..
MISSION_ACK), checks the download equals the upload, and reports the median of ``--repeats`` runs.
Target: 1000 items in under 1 s each way.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

SIZES = (100, 1000)
TARGET_1000_S = 1.0


def machine_info() -> dict:
    from .machine import machine_info as shared

    return shared() | {"cpus": os.cpu_count()}


def _start_server(state_dir: str) -> tuple[subprocess.Popen, int]:
    cmd = [sys.executable, "-m", "autopilot.links.mavlink", "--connect", "udpin:127.0.0.1:0", "--state-dir",
           state_dir, "--max-items", str(max(SIZES))]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            text=True, env=dict(os.environ, MAVLINK20="1"))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("READY"):
            return proc, int(line.rsplit("port=", 1)[1])
    proc.kill()
    raise RuntimeError("benchmark server did not start")


def run(repeats: int = 5) -> dict:
    from mission import model as mm
    from mission.client import MissionClient

    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="auv-bench-mavlink-") as d:
        proc, port = _start_server(d)
        try:
            with MissionClient(f"udpout:127.0.0.1:{port}", timeout_s=1.0) as c:
                for n in SIZES:
                    m = mm.Mission(tuple(mm.waypoint(0.5 * i, 0.25 * i, 1.0 + i % 50, 2.0) for i in range(n)))
                    ups, downs = [], []
                    for _ in range(repeats):
                        t0 = time.perf_counter()
                        c.upload(m)
                        t1 = time.perf_counter()
                        back = c.download()
                        t2 = time.perf_counter()
                        if not back.same(m.normalized()):
                            raise RuntimeError(f"download of {n} items differs from the upload")
                        ups.append(t1 - t0)
                        downs.append(t2 - t1)
                    results[f"upload_{n}_s"] = statistics.median(ups)
                    results[f"download_{n}_s"] = statistics.median(downs)
                    results[f"upload_{n}_all_s"] = ups
                    results[f"download_{n}_all_s"] = downs
        finally:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
    results["repeats"] = repeats
    results["transport"] = "udp loopback, server in its own process"
    results["machine"] = machine_info()
    results["target_1000_s"] = TARGET_1000_S
    results["meets_target"] = (results["upload_1000_s"] < TARGET_1000_S
                               and results["download_1000_s"] < TARGET_1000_S)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-bench mavlink", description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--repeats", type=int, default=5, help="runs per size (median reported)")
    args = ap.parse_args(argv if argv is not None else sys.argv[1:])
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    r = run(args.repeats)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    mi = r["machine"]
    print(f"MAVLink mission protocol over UDP loopback (median of {r['repeats']})")
    print(f"machine: {mi['cpu']} x{mi['cpus']}, {mi['platform']}, Python {mi['python']}")
    print(f"{'items':>6} {'upload s':>10} {'download s':>11} {'upload items/s':>15} {'download items/s':>17}")
    for n in SIZES:
        u, d = r[f"upload_{n}_s"], r[f"download_{n}_s"]
        print(f"{n:>6} {u:>10.3f} {d:>11.3f} {n / u:>15.0f} {n / d:>17.0f}")
    print(f"target: 1000 items < {TARGET_1000_S:g} s each way: {'met' if r['meets_target'] else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
