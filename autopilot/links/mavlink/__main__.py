"""``python -m autopilot.links.mavlink``: serve the standalone vehicle over MAVLink.

Prints one line ``READY <connection> port=<n>`` on stdout once the link is open, then serves until
SIGINT/SIGTERM or until stdin reaches end of file (with ``--exit-on-eof``).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig, load_signing_key
from autopilot.links.mavlink.vehicle import StandaloneVehicle
from mission.model import Origin


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m autopilot.links.mavlink",
                                 description="MAVLink vehicle side serving a standalone in-memory vehicle")
    ap.add_argument("--connect", default="udpin:127.0.0.1:14550",
                    help="pymavlink connection string (udpin:/tcpin: on 127.0.0.1)")
    ap.add_argument("--state-dir", required=True, help="directory for the persisted mission and parameters")
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--compid", type=int, default=1)
    ap.add_argument("--origin", default="0,0,0", help="LAT,LON[,ALT] of the local origin (degrees, m AMSL)")
    ap.add_argument("--max-items", type=int, default=1000)
    ap.add_argument("--mission-timeout", type=float, default=1.5, help="mission item timeout, s")
    ap.add_argument("--mission-retries", type=int, default=5)
    ap.add_argument("--signing-key", help="key file: enables MAVLink 2 signing; unsigned packets are ignored")
    ap.add_argument("--pose", help="fixed state x,y,z,theta,psi,u,v,w,q,r (SI) the vehicle reports")
    ap.add_argument("--no-nav", action="store_true", help="report no navigation solution (arming refused)")
    ap.add_argument("--exit-on-eof", action="store_true", help="stop when stdin is closed")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    o = [float(v) for v in args.origin.split(",")]
    origin = Origin(o[0], o[1], o[2] if len(o) > 2 else 0.0)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    cfg = ServerConfig(connect=args.connect, state_dir=args.state_dir, system_id=args.sysid,
                       component_id=args.compid, origin=origin, max_items=args.max_items,
                       mission_timeout_s=args.mission_timeout, mission_retries=args.mission_retries,
                       signing_key=key)
    pose = tuple(float(v) for v in args.pose.split(",")) if args.pose else (0.0,) * 10
    vehicle = StandaloneVehicle(None if args.no_nav else pose, nav_valid=not args.no_nav)
    server = MavlinkServer(vehicle, cfg)
    for w in server.warnings:
        print(f"warning: {w}", file=sys.stderr)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    signal.signal(signal.SIGINT, lambda *a: stop.set())
    server.start()
    print(f"READY {args.connect} port={server.local_port}", flush=True)
    if args.exit_on_eof:
        threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    try:
        while not stop.wait(0.5):
            pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
