"""``auv-log``: flight logs for viewers.

    auv-log export RUNDIR [-o FILE.mcap]    # one MCAP file from a run's logs (default RUNDIR/run.mcap)
    auv-log info FILE.mcap                  # its channels, schemas, message counts and time span
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _export(args) -> int:
    from autopilot.logs.export import export_run

    out = Path(args.output) if args.output else Path(args.run_dir) / "run.mcap"
    try:
        counts = export_run(args.run_dir, out)
    except FileNotFoundError as exc:
        print(f"auv-log: {exc}", file=sys.stderr)
        return 2
    print(f"{out}: {sum(counts.values())} messages on {len(counts)} channels")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:<28}{n:>9}")
    return 0


def _info(args) -> int:
    from mcap.reader import make_reader

    try:
        with open(args.file, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except (OSError, Exception) as exc:   # the reader raises its own types for a file that is not MCAP
        print(f"auv-log: {args.file}: {exc}", file=sys.stderr)
        return 2
    stats = summary.statistics
    span = (stats.message_end_time - stats.message_start_time) / 1e9 if stats.message_count else 0.0
    print(f"{args.file}: {stats.message_count} messages, {len(summary.channels)} channels, {span:.2f} s")
    for cid, ch in sorted(summary.channels.items(), key=lambda kv: kv[1].topic):
        schema = summary.schemas.get(ch.schema_id)
        n = stats.channel_message_counts.get(cid, 0)
        print(f"  {ch.topic:<28}{n:>9}  {schema.name if schema else '-'} ({ch.message_encoding})")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-log", description="Flight logs in MCAP, for PlotJuggler and Foxglove.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    ex = sub.add_parser("export", help="one MCAP file from a run folder's logs")
    ex.add_argument("run_dir")
    ex.add_argument("-o", "--output", help="the MCAP file (default RUNDIR/run.mcap)")
    ex.set_defaults(fn=_export)
    info = sub.add_parser("info", help="channels and message counts of an MCAP file")
    info.add_argument("file")
    info.set_defaults(fn=_info)
    args = ap.parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
