"""``auv-campaign``: robustness campaigns, many closed-loop runs drawn from distributions, on Dask.

    auv-campaign run SPEC.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--runs N] [--seed S] [--no-report]
    auv-campaign run SPEC.yaml --loop daemon --sample K [--out DIR]   (K runs in software in the loop)
    auv-campaign report DIR
    auv-campaign replay DIR RUN_ID --out RUNDIR [--no-plot] [--no-mcap]
    auv-campaign compare DIR_A DIR_B [--out FILE.html]

The default campaign is ``autopilot/campaign/examples/default.yaml`` (about 15 s on 2 cores).
``run`` on a directory that holds part of the same campaign flies only the runs it lacks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.core.params import ConfigError

EXAMPLES_DIR = Path(__file__).with_name("examples")
DEFAULT_SPEC = EXAMPLES_DIR / "default.yaml"
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-campaign", description="Robustness campaigns of closed-loop runs on Dask")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a campaign (resumes a partly flown DIR)")
    run.add_argument("spec", nargs="?", default=str(DEFAULT_SPEC),
                     help=f"campaign file (default: {DEFAULT_SPEC.relative_to(EXAMPLES_DIR.parent.parent.parent)})")
    run.add_argument("--out", default=None, help="campaign directory (results.parquet, report.html); required but "
                                                   "with --loop daemon (default runs/campaign-<name>)")
    run.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default: one per core)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (started with `dask scheduler`)")
    run.add_argument("--runs", type=int, default=None, help="override the campaign's run count")
    run.add_argument("--seed", type=int, default=None, help="override the campaign's seed")
    run.add_argument("--no-report", action="store_true", help="skip report.html at the end")
    run.add_argument("--loop", choices=("in-process", "daemon"), default="in-process",
                     help="daemon: fly --sample K of the runs through the real daemon in lock step and compare "
                          "them with the same runs in-process (DIR/sil_sample.json)")
    run.add_argument("--sample", type=int, default=None, metavar="K", help="with --loop daemon: how many runs")
    rep = sub.add_parser("report", help="write DIR/report.html")
    rep.add_argument("dir")
    rpl = sub.add_parser("replay", help="re-fly one run through the auv-sim harness")
    rpl.add_argument("dir")
    rpl.add_argument("run_id", type=int)
    rpl.add_argument("--out", required=True, help="run folder: summary.json, timeseries.csv, plots")
    rpl.add_argument("--no-plot", action="store_true")
    rpl.add_argument("--no-mcap", action="store_true", help="skip RUNDIR/run.mcap (as auv-sim run --no-mcap)")
    cmp_ = sub.add_parser("compare", help="two campaigns side by side in one report")
    cmp_.add_argument("dir_a")
    cmp_.add_argument("dir_b")
    cmp_.add_argument("--out", default=None, help="report file (default: DIR_A/compare.html)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        print(f"auv-campaign: {exc}", file=sys.stderr)
        return 2


def cmd_run(args) -> int:
    from .executor import ChunksLost, Progress, run_campaign
    from .spec import load_spec

    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers: the cluster at --scheduler has its own workers; give one or the other")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    spec = load_spec(args.spec).with_overrides(args.runs, args.seed)
    if args.loop == "daemon":
        return cmd_run_sil_sample(args, spec)
    if args.sample is not None:
        raise ConfigError("--sample: only with --loop daemon")
    if args.out is None:
        raise ConfigError("--out: required (the campaign directory)")
    out = Path(args.out)
    prepare_compiled_simulator()
    try:
        table = run_campaign(spec, out, args.workers, args.scheduler, Progress(), report=not args.no_report)
    except ChunksLost as exc:
        print(f"auv-campaign: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        from .results import done_run_ids

        print(f"\nauv-campaign: interrupted with {len(done_run_ids(out))} of {spec.runs} runs written; "
              f"the same command resumes", file=sys.stderr)
        return EXIT_INTERRUPTED
    converged = sum(table.column("converged").to_pylist())
    failed = sum(1 for f in table.column("failure").to_pylist() if f)
    print(f"{table.num_rows} runs: {converged} converged, {failed} failed; wrote {out / 'results.parquet'}"
          + ("" if args.no_report else f" and {out / 'report.html'}"))
    print(python_steps_line(table, spec))
    for i, name in enumerate(spec.baselines()):
        run_baseline(args, spec, out, name, first=i == 0, several=len(spec.baselines()) > 1)
    return 0


#: what each ``baseline:`` flies, as the terminal says it
BASELINE_TITLES = {"paper": "the paper's controller", "pid": "the PID baseline"}


def run_baseline(args, spec, out: Path, name: str, first: bool = True, several: bool = False) -> None:
    """``baseline: NAME``: that controller on the same draws, into DIR/baseline-NAME, and
    DIR/compare.html (this campaign as A, the baseline as B); with several baselines each also
    gets DIR/compare-NAME.html, and compare.html is the first one's."""
    from .executor import Progress, run_campaign
    from .report import write_compare

    base_dir, title = out / f"baseline-{name}", BASELINE_TITLES[name]
    print(f"baseline: {title} on the same {spec.runs} draws -> {base_dir}")
    base = run_campaign(spec.baseline_spec(name), base_dir, args.workers, args.scheduler, Progress(),
                        report=not args.no_report)
    converged = sum(base.column("converged").to_pylist())
    print(f"baseline: {base.num_rows} runs: {converged} converged ({title})")
    if args.no_report:
        return
    pages = ([out / "compare.html"] if first else []) + ([out / f"compare-{name}.html"] if several else [])
    for page in pages:
        print(f"wrote {write_compare(out, base_dir, page)}")


def python_steps_line(table, spec) -> str:
    """How much of the campaign the compiled loop flew: the share of vehicle-steps Python took."""
    left = [v for v in table.column("steps_in_python").to_pylist() if v is not None]
    steps = int(round((spec.duration_s or 0.0) * spec.rate_hz)) * table.num_rows
    if not steps:
        return f"steps in Python: {int(sum(left))}"
    return f"steps in Python (outside the compiled loop): {int(sum(left))} of {steps} ({100.0 * sum(left) / steps:.3f} %)"


def cmd_run_sil_sample(args, spec) -> int:
    """``run --loop daemon --sample K``: the sample in SIL against in-process; 0 when every run flew."""
    from .sil_sample import RESULT_FILE, run_sample

    if args.sample is None:
        raise ConfigError("--loop daemon: give --sample K (how many of the campaign's runs to fly in SIL)")
    if args.workers is not None or args.scheduler is not None:
        raise ConfigError("--loop daemon: the SIL runs fly one after another here (no --workers / --scheduler)")
    out = Path(args.out) if args.out is not None else Path("runs") / f"campaign-{spec.name}"
    result = run_sample(spec, args.sample, out)
    print(f"{len(result['sample'])} runs in SIL (runs {', '.join(map(str, result['sample']))}); "
          f"largest position gap to in-process {result['max_position_gap_m']:.3g} m")
    for metric, worst in result["max_metric_difference"].items():
        if worst is not None:
            print(f"  {metric:<24} largest difference {worst['difference']:.4g} "
                  f"({worst['relative_difference']:.2g} relative, run {worst['run_id']})")
    if result["passed_over_not_flyable"]:
        print(f"  passed over {result['passed_over_not_flyable']} runs with actuator_limits false (the daemon "
              "always allocates)")
    print(f"wrote {out / RESULT_FILE}")
    return 0 if all(r["sil_ok"] for r in result["runs"]) else 1


def cmd_report(args) -> int:
    from .report import write_report

    print(f"wrote {write_report(Path(args.dir))}")
    return 0


def cmd_replay(args) -> int:
    from .replay import replay

    out = Path(args.out)
    result = replay(Path(args.dir), args.run_id, out, plot=not args.no_plot)
    m, row = result["metrics"], result["row"]
    for k, v in m.items():
        print(f"  {k:<24} {v!r}")
    print(f"wrote {out}/summary.json" + ("" if m["failure"] else ", timeseries.csv" + ("" if args.no_plot else " and plots")))
    if not m["failure"]:
        from autopilot.sim.cli import write_mcap_log

        write_mcap_log(args)
    if row is None:
        print("no results.parquet row to compare with (campaign not flown yet?)")
        return 0
    if result["mismatched"]:
        print(f"DIFFERS from the campaign's row in: {', '.join(result['mismatched'])}", file=sys.stderr)
        return 1
    print("metrics equal the campaign's row")
    return 0


def cmd_compare(args) -> int:
    from .report import write_compare

    a, b = Path(args.dir_a), Path(args.dir_b)
    print(f"wrote {write_compare(a, b, Path(args.out) if args.out else a / 'compare.html')}")
    return 0


COMMANDS = {"run": cmd_run, "report": cmd_report, "replay": cmd_replay, "compare": cmd_compare}

def prepare_compiled_simulator() -> None:
    """Compile the control law and the batched loop here, once, and say so: the first campaign on a machine
    spends a minute or two on it (numba, cached on disk for every later run and every local worker)."""
    import time

    from autopilot.sim import batch
    from autopilot.sim.batch import closed_loop

    print("auv-campaign: loading the compiled simulator (the first campaign on a machine compiles it, "
          "1-3 min; cached after) ...", flush=True)
    t0 = time.monotonic()
    batch.fly([batch.prepare("paper", duration=0.05)])
    took = time.monotonic() - t0
    compiled = sum(closed_loop.advance.stats.cache_misses.values()) > 0
    print(f"auv-campaign: compiled simulator {'compiled' if compiled else 'loaded from the cache'} in {took:.0f} s",
          flush=True)


if __name__ == "__main__":
    sys.exit(main())
