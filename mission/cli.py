"""``auv-mission``: validate, upload, download, clear and start missions over MAVLink.

    auv-mission validate FILE
    auv-mission upload FILE --connect udpout:127.0.0.1:14550
    auv-mission download [-o FILE] --connect URL
    auv-mission clear --connect URL
    auv-mission start [--arm] [--first N] --connect URL
    auv-mission set-current SEQ --connect URL
    auv-mission arm | disarm --connect URL
    auv-mission param NAME [VALUE] --connect URL
    auv-mission convert IN OUT

FILE is QGC WPL 110 (.txt/.waypoints), QGroundControl .plan, or our YAML (.yaml). On failure the exit
code is 1 and one line on stderr says why (2 for a usage error).
"""

from __future__ import annotations

import argparse
import sys

from mission import formats
from mission import model as mm

TYPES = {"mission": 0, "fence": 1, "rally": 2, "all": 255}


def _origin(text: str) -> mm.Origin:
    v = [float(x) for x in text.split(",")]
    if len(v) not in (2, 3):
        raise argparse.ArgumentTypeError("origin is LAT,LON[,ALT]")
    return mm.Origin(v[0], v[1], v[2] if len(v) == 3 else 0.0)


def build_parser() -> argparse.ArgumentParser:
    link = argparse.ArgumentParser(add_help=False)
    link.add_argument("--connect", default="udpout:127.0.0.1:14550",
                      help="pymavlink connection string of the vehicle (default %(default)s)")
    link.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (32 bytes, 64 hex, or a passphrase)")
    link.add_argument("--target-system", type=int, default=1)
    link.add_argument("--target-component", type=int, default=1)
    link.add_argument("--timeout", type=float, default=1.5, help="per-message timeout, s (default %(default)s)")
    link.add_argument("--retries", type=int, default=5)
    link.add_argument("-q", "--quiet", action="store_true", help="no progress output")

    ap = argparse.ArgumentParser(prog="auv-mission",
                                 description="Validate, upload, download, clear and start AUV missions over MAVLink.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("validate", help="check a mission file against the vehicle's rules")
    p.add_argument("file")
    p.add_argument("--depth-max", type=float, default=100.0)
    p.add_argument("--max-items", type=int, default=1000)
    p.add_argument("--speed-max", type=float, default=2.5)
    p.add_argument("--origin", type=_origin, default=None,
                   help="LAT,LON[,ALT] of the vehicle's origin (default: the file's, else 0,0)")
    p = sub.add_parser("upload", parents=[link], help="upload a mission file")
    p.add_argument("file")
    p = sub.add_parser("download", parents=[link], help="download the vehicle's mission")
    p.add_argument("-o", "--output", help="file to write (format from its extension); default: YAML on stdout")
    p.add_argument("--type", choices=["mission", "fence", "rally"], default="mission")
    p = sub.add_parser("clear", parents=[link], help="clear the vehicle's mission")
    p.add_argument("--type", choices=list(TYPES), default="mission")
    p = sub.add_parser("start", parents=[link], help="start the mission (MISSION_START)")
    p.add_argument("--first", type=int, default=0)
    p.add_argument("--arm", action="store_true", help="arm first")
    p = sub.add_parser("set-current", parents=[link], help="set the current mission item")
    p.add_argument("seq", type=int)
    sub.add_parser("arm", parents=[link], help="arm the vehicle")
    sub.add_parser("disarm", parents=[link], help="disarm the vehicle")
    p = sub.add_parser("param", parents=[link], help="read (NAME) or set (NAME VALUE) a vehicle parameter")
    p.add_argument("name")
    p.add_argument("value", nargs="?", type=float)
    p = sub.add_parser("convert", help="convert a mission file to another format")
    p.add_argument("input")
    p.add_argument("output")
    return ap


class _Progress:
    def __init__(self, verb: str, quiet: bool):
        self.verb, self.quiet = verb, quiet
        self.tty = sys.stderr.isatty()
        self.last = -1

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self.tty:
            print(f"\r{self.verb} {done}/{total}", end="", file=sys.stderr, flush=True)
        else:
            step = max(1, total // 10)
            if done == total or done // step != self.last:
                self.last = done // step
                print(f"{self.verb} {done}/{total}", file=sys.stderr, flush=True)

    def end(self) -> None:
        if self.tty and not self.quiet:
            print(file=sys.stderr)


def _client(args):
    from autopilot.links.mavlink.server import load_signing_key
    from mission.client import MissionClient

    key = load_signing_key(args.signing_key) if args.signing_key else None
    c = MissionClient(args.connect, target_system=args.target_system, target_component=args.target_component,
                      timeout_s=args.timeout, retries=args.retries, signing_key=key,
                      connect_timeout_s=max(1.0, args.timeout * 3))
    c.connect()
    return c


def run(args) -> int:
    if args.cmd == "validate":
        m = formats.load(args.file)
        origin = args.origin or formats.file_origin(args.file) or mm.Origin()
        args.origin = origin
        limits = mm.MissionLimits(depth_max_m=args.depth_max, max_items=args.max_items,
                                  speed_max_mps=args.speed_max, origin=origin)
        problems = mm.mission_problems(m, limits)
        if problems:
            for pr in problems:
                print(f"{args.file}: {pr}", file=sys.stderr)
            raise _Fail(f"{args.file}: {len(problems)} problem(s), first: {problems[0]}")
        wps = mm.to_waypoints(m, args.origin, 1.5, 4.0)
        print(f"{args.file}: OK, {len(m)} items, {len(wps)} waypoints, path {_length(wps):.0f} m, "
              f"deepest {max((w.depth_m for w in wps), default=0):.1f} m")
        return 0
    if args.cmd == "convert":
        m = formats.load(args.input)
        formats.save(m, args.output)
        print(f"{args.input} -> {args.output}: {len(m)} items")
        return 0
    if args.cmd == "upload":
        m = formats.load(args.file)
        c = _client(args)
        try:
            pr = _Progress("uploading", args.quiet)
            try:
                c.upload(m, progress=pr)
            finally:
                pr.end()
        finally:
            c.close()
        print(f"uploaded {len(m)} items from {args.file}")
        return 0
    if args.cmd == "download":
        c = _client(args)
        try:
            pr = _Progress("downloading", args.quiet)
            try:
                m = c.download(TYPES[args.type], progress=pr)
            finally:
                pr.end()
        finally:
            c.close()
        if args.output:
            formats.save(m, args.output)
            print(f"downloaded {len(m)} items to {args.output}")
        else:
            sys.stdout.write(formats.format_yaml(m))
        return 0
    c = _client(args)
    try:
        if args.cmd == "clear":
            c.clear(TYPES[args.type])
            print(f"cleared {args.type}")
        elif args.cmd == "start":
            if args.arm:
                c.arm(True)
            c.start(args.first)
            print(f"mission started at item {args.first}")
        elif args.cmd in ("arm", "disarm"):
            c.arm(args.cmd == "arm")
            print(f"{args.cmd}ed")
        elif args.cmd == "param":
            if args.value is None:
                print(f"{args.name} = {c.get_param(args.name):g}")
            else:
                print(f"{args.name} = {c.set_param(args.name, args.value):g}")
        elif args.cmd == "set-current":
            c.set_current(args.seq)
            print(f"current item set to {args.seq}")
    finally:
        c.close()
    return 0


class _Fail(Exception):
    pass


def _length(wps) -> float:
    import math
    pts = [(0.0, 0.0, 0.0)] + [(w.north_m, w.east_m, w.depth_m) for w in wps]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from mission.client import MissionError

    try:
        return run(args)
    except (_Fail, MissionError, formats.FormatError, OSError, ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"auv-mission: error: {msg}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("auv-mission: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
