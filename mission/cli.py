"""``auv-mission``: validate, upload, download, clear and start missions over MAVLink.

    auv-mission validate FILE
    auv-mission upload FILE --connect udpout:127.0.0.1:14550
    auv-mission download [-o FILE] --connect URL
    auv-mission clear --connect URL
    auv-mission start [--arm] [--first N | --resume] --connect URL
    auv-mission set-current SEQ --connect URL
    auv-mission arm | disarm --connect URL
    auv-mission param NAME [VALUE] --connect URL
    auv-mission convert IN OUT
    auv-mission survey --polygon "N,E N,E N,E ..." --spacing M --depth M [...] -o FILE
    auv-mission plot FILE -o PNG

FILE is QGC WPL 110 (.txt/.waypoints), QGroundControl .plan, or our YAML (.yaml). A .plan's geoFence
and rallyPoints are the fence and rally lists: ``upload`` sends all three (fence, then rally, then
the mission, so that the mission is checked against its own fence), ``download -o X.plan`` and
``convert`` keep them. On failure the exit code is 1 and one line on stderr says why (2 for a
usage error).
"""

from __future__ import annotations

import argparse
import sys

from mission import fence as geofence
from mission import formats
from mission import model as mm
from mission import plan_fence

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
    p.add_argument("--resume", action="store_true",
                   help="fly on from the vehicle's persisted item and DO_JUMP counters (after a stop or restart)")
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
    _survey_parser(sub)
    p = sub.add_parser("plot", help="plan view and depth profile of a mission file (PNG), fence drawn")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True, help="PNG file to write")
    p.add_argument("--origin", type=_origin, default=None, help="LAT,LON[,ALT] (default: the file's, else 0,0)")
    return ap


def _survey_parser(sub) -> None:
    p = sub.add_parser("survey", help="write a lawnmower survey over a polygon (YAML, WPL or .plan by extension)")
    p.add_argument("--polygon", required=True, help='vertices "N,E N,E N,E ..." in metres from the origin')
    p.add_argument("--spacing", type=float, required=True, help="distance between survey lines, m")
    p.add_argument("--depth", type=float, required=True, help="survey depth, m")
    p.add_argument("--heading", type=float, default=None,
                   help="direction of the lines, degrees from north (default: along the polygon's longest edge)")
    p.add_argument("--speed", type=float, default=None, help="survey speed, m/s (default: the vehicle's cruise speed)")
    p.add_argument("--repeat", type=int, default=1, help="fly the pattern N times (DO_JUMP)")
    p.add_argument("--turn-radius", type=float, default=None,
                   help="the vehicle's turn radius, m (default: speed / GUI_R_MAX of the shipped config)")
    p.add_argument("--fence-margin", type=float, default=None, metavar="M",
                   help=".plan only: add an inclusion fence around the pattern, M metres outside it")
    p.add_argument("-o", "--output", required=True)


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
        m, fence, rally = plan_fence.load_all(args.file)
        origin = args.origin or formats.file_origin(args.file) or mm.Origin()
        args.origin = origin
        limits = mm.MissionLimits(depth_max_m=args.depth_max, max_items=args.max_items,
                                  speed_max_mps=args.speed_max, origin=origin)
        problems = mm.mission_problems(m, limits) + _fence_problems(m, fence, rally, limits)
        _turn_warnings(args.file, m, origin)
        if problems:
            for pr in problems:
                print(f"{args.file}: {pr}", file=sys.stderr)
            raise _Fail(f"{args.file}: {len(problems)} problem(s), first: {problems[0]}")
        wps = mm.to_waypoints(m, args.origin, 1.5, 4.0)
        print(f"{args.file}: OK, {len(m)} items, {len(wps)} waypoints, {_path_text(m, args.origin)}, "
              f"deepest {max((w.depth_m for w in wps), default=0):.1f} m")
        return 0
    if args.cmd == "convert":
        m, fence, rally = plan_fence.load_all(args.input)
        _save(m, fence, rally, args.output, formats.file_origin(args.input))
        print(f"{args.input} -> {args.output}: {len(m)} items")
        return 0
    if args.cmd == "survey":
        return _survey(args)
    if args.cmd == "plot":
        from mission import plot, survey_file

        m, fence, _rally = plan_fence.load_all(args.file)
        origin = args.origin or formats.file_origin(args.file) or mm.Origin()
        plot.plot_mission(m, fence, origin, args.output, title=args.file,
                          polygon=survey_file.load_polygon(args.file))
        print(f"{args.file} -> {args.output}")
        return 0
    if args.cmd == "upload":
        m, fence, rally = plan_fence.load_all(args.file)
        is_plan = formats.detect_format(args.file) == "plan"
        # a .plan is a whole plan, as QGroundControl sends it (an empty section clears the vehicle's);
        # the fence goes first so that the mission is checked against it, not against the last site's
        lists = [fence, rally, m] if is_plan else [m]
        c = _client(args)
        try:
            for lst in lists:
                pr = _Progress(f"uploading {mm.MISSION_TYPE_NAMES[lst.mission_type]}", args.quiet)
                try:
                    c.upload(lst, progress=pr)
                finally:
                    pr.end()
        finally:
            c.close()
        extra = f", fence {len(fence)} items, rally {len(rally)} points" if is_plan else ""
        print(f"uploaded {len(m)} items from {args.file}{extra}")
        return 0
    if args.cmd == "download":
        whole_plan = bool(args.output) and args.type == "mission" and formats.detect_format(args.output) == "plan"
        types = (0, 1, 2) if whole_plan else (TYPES[args.type],)
        c = _client(args)
        try:
            got = {}
            for t in types:
                pr = _Progress(f"downloading {mm.MISSION_TYPE_NAMES[t]}", args.quiet)
                try:
                    got[t] = c.download(t, progress=pr)
                finally:
                    pr.end()
        finally:
            c.close()
        m = got[types[0]]
        if whole_plan:
            _save(m, got[1], got[2], args.output, None)
            print(f"downloaded {len(m)} items, fence {len(got[1])} items, rally {len(got[2])} points "
                  f"to {args.output}")
        elif args.output:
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
            if args.resume:
                print(f"mission resumed at item {c.resume()}")
            else:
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


def _save(m: mm.Mission, fence: mm.Mission, rally: mm.Mission, path: str, origin: mm.Origin | None) -> None:
    """Write a mission file; a .plan takes the fence and rally too, other formats cannot (said on stderr)."""
    if formats.detect_format(path) == "plan":
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(plan_fence.format_plan(m, fence, rally, origin))
        return
    if len(fence) or len(rally):
        print(f"auv-mission: warning: {path}: fence ({len(fence)} items) and rally ({len(rally)} points) "
              "not kept (only a .plan holds them)", file=sys.stderr)
    formats.save(m, path, origin=origin)


def _fence_problems(m: mm.Mission, fence: mm.Mission, rally: mm.Mission, limits: mm.MissionLimits) -> list[str]:
    """The fence and rally lists' own problems, then the mission's legs that leave the fence."""
    out = [f"fence {p}" for p in mm.mission_problems(fence, limits)]
    out += [f"rally {p}" for p in mm.mission_problems(rally, limits)]
    if not out:
        try:
            out += [str(e) for e in geofence.mission_problems(m, fence, limits.origin, rally=rally)]
        except mm.ValidationError as e:
            out.append(f"fence {e}")
    return out


def _turn_warnings(path: str, m: mm.Mission, origin: mm.Origin) -> None:
    """Legs too short to turn into and settle on (a warning: the vehicle flies them, loosely)."""
    from mission import survey

    for w in survey.turn_warnings(m, origin):
        print(f"{path}: warning: {w}", file=sys.stderr)


def _survey(args) -> int:
    from mission import survey, survey_file

    try:
        polygon = [tuple(float(v) for v in pair.split(",")) for pair in args.polygon.split()]
    except ValueError:
        raise _Fail('--polygon: expected "N,E N,E N,E ..." (metres)') from None
    if any(len(p) != 2 for p in polygon):
        raise _Fail('--polygon: expected "N,E N,E N,E ..." (metres)')
    plan = survey.plan_survey(polygon, args.spacing, args.depth, heading_deg=args.heading, speed_mps=args.speed,
                              repeat=args.repeat, turn_radius_m=args.turn_radius)
    fence = mm.Mission((), mm.MISSION_TYPE_FENCE)
    if args.fence_margin is not None:
        if formats.detect_format(args.output) != "plan":
            raise _Fail("--fence-margin needs a .plan output (only a .plan holds a fence)")
        fence = survey.fence_around(plan, args.fence_margin)
    if formats.detect_format(args.output) == "yaml":  # say what it is, for whoever reads the file
        legs = " ".join(f"{a}-{b}" for a, b in plan.survey_legs)
        comment = (f"auv-mission survey: {len(plan.lines)} lines {args.spacing:g} m apart at {args.depth:g} m, "
                   f"turn radius {plan.turn_radius_m:.1f} m\nsurvey legs (items, polygon edge to edge): {legs}")
        with open(args.output, "w", encoding="utf-8") as fh:
            fh.write(formats.format_yaml(plan.mission, comment=comment, sections=survey_file.section(plan.polygon)))
    else:
        _save(plan.mission, fence, mm.Mission((), mm.MISSION_TYPE_RALLY), args.output, None)
    print(f"{args.output}: {len(plan.lines)} lines x {args.repeat}, {len(plan.mission)} items, "
          f"turn radius {plan.turn_radius_m:.1f} m, lead-in {plan.lead_in_m:.0f} m, "
          f"{_path_text(plan.mission, mm.Origin())}")
    return 0


def _path_text(m: mm.Mission, origin: mm.Origin) -> str:
    """The one path length both commands print, saying what it counts, and the planned time."""
    from mission.flight_plan import planned_flight

    f = planned_flight(m, origin=origin)
    when = "never ends" if f.time_s == float("inf") else f"{f.time_s / 60:.0f} min planned"
    return f"path {f.length_m:.0f} m (from the origin, repeats and jumps flown), {when}"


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
