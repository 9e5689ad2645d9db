"""The same run in software in the loop and in-process, side by side (issue 11: the figures in SIL).

    python -m autopilot.sim.sil_compare [--scenario paper] [--current 0.2@45] [--nav-noise default]
                                        [--nav-seed 11] [--current-compensation] [--duration S] --out DIR

flies the run twice with the same seed: the daemon over the CAN hub (:func:`autopilot.sim.sil.run_sil`,
lock step) and the in-process harness with the plant FMU, actuator limits and the daemon's
actuator-aware controller (what the daemon flies). Writes ``DIR/sil_vs_in_process.json`` (each
loop's ``steady_error_m``, ``nav_position_error_rms_m``-style figures, ``command_rms_change``, and
the largest position gap between the two over time [m]) and ``DIR/sil_vs_in_process.png`` (the
position error of both loops over time, and their gap).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

#: summary figures compared between the loops (issue 11's)
FIGURES = ("settle_time_1m_s", "settle_time_0p1m_s", "final_position_error_m", "steady_error_m",
           "command_rms_change", "estimate_ratio_min", "estimate_ratio_max")


def compare_loops(out: Path, scenario: str = "paper", current=None, nav_noise: str = "default", nav_seed: int = 11,
                  current_compensation: bool = False, duration_s: float | None = None) -> dict:
    """Fly both loops; the comparison (see the module docstring), also written to ``out``."""
    from .harness import position_errors, run_scenario
    from .navigation_errors import from_choice
    from .sil import run_sil

    out = Path(out)
    controller = {"controller.actuator_aware": True, "controller.current_compensation": current_compensation}
    sil = run_sil(scenario=scenario, out=out / "sil", duration=duration_s, plot=False, current=current,
                  nav_errors=from_choice(nav_noise, nav_seed), overrides=controller)
    ref = run_scenario(scenario, plant="fmu", duration=duration_s, record_estimates=True, current=current,
                       actuator_limits=True, actuator_aware=True, current_compensation=current_compensation,
                       nav_errors=from_choice(nav_noise, nav_seed))
    t, sil_pos = _positions(out / "sil" / "timeseries.csv")
    gaps = [math.dist(p, s[:3]) for p, s in zip(sil_pos, ref.states)]
    result = {
        "scenario": scenario, "current": ref.summary.get("current"), "nav_noise": ref.summary.get("nav_noise"),
        "current_compensation": current_compensation, "duration_s": ref.summary["duration_s"],
        "ticks": {"sil": len(sil_pos), "in_process": len(ref.states)},
        "max_position_gap_m": max(gaps) if gaps and len(sil_pos) == len(ref.states) else math.inf,
        "sil": {k: sil.summary.get(k) for k in FIGURES}, "in_process": {k: ref.summary.get(k) for k in FIGURES},
        "sil_ok": sil.ok,
    }
    (out / "sil_vs_in_process.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    _plot(out / "sil_vs_in_process.png", t, _errors(sil_pos, ref.refs), position_errors(ref), gaps, result)
    return result


def _positions(path: Path):
    import csv

    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [float(r["t"]) for r in rows], [(float(r["x"]), float(r["y"]), float(r["z"])) for r in rows]


def _errors(positions, refs) -> list[float]:
    return [math.dist(p, r[:3]) for p, r in zip(positions, refs)]


def _plot(path: Path, t, sil_err, ref_err, gaps, result) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = min(len(t), len(sil_err), len(ref_err), len(gaps))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    top.semilogy(t[:n], ref_err[:n], label="in-process", lw=1.5)
    top.semilogy(t[:n], sil_err[:n], "--", label="SIL (daemon over the CAN hub)", lw=1.0)
    top.set_ylabel("position error [m]")
    top.legend()
    comp = "on" if result["current_compensation"] else "off"
    cur, nav = result["current"] or {}, result["nav_noise"] or {}
    top.set_title(f"{result['scenario']}: current {cur.get('speed_mps', 0):g} m/s toward "
                  f"{cur.get('direction_deg', 0):g} deg, nav noise {nav.get('model', 'off')} (seed "
                  f"{nav.get('seed', '-')}), current compensation {comp}", fontsize=9)
    bottom.plot(t[:n], [g * 100 for g in gaps[:n]], color="k", lw=1.0)
    bottom.set_ylabel("|SIL - in-process| [cm]")
    bottom.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from .ocean import Current

    ap = argparse.ArgumentParser(prog="python -m autopilot.sim.sil_compare", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--current", type=Current.parse, default=Current.parse("0.2@45"), metavar="SPEED[@DIRECTION_DEG]")
    ap.add_argument("--nav-noise", default="default")
    ap.add_argument("--nav-seed", type=int, default=11)
    ap.add_argument("--current-compensation", action="store_true")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    r = compare_loops(Path(args.out), args.scenario, args.current, args.nav_noise, args.nav_seed,
                      args.current_compensation, args.duration)
    print(f"largest position gap SIL - in-process: {r['max_position_gap_m'] * 100:.3f} cm over {r['duration_s']:g} s")
    for k in ("steady_error_m", "final_position_error_m", "settle_time_0p1m_s"):
        print(f"  {k:<24} SIL {r['sil'][k]!r:<24} in-process {r['in_process'][k]!r}")
    print(f"wrote {args.out}/sil_vs_in_process.json and .png")
    return 0 if r["sil_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
