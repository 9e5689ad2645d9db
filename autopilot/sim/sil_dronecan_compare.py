"""The same mission in SIL over the DBC protocol and over DroneCAN, compared.

``python -m autopilot.sim.sil_dronecan_compare [--mission FILE] --out DIR`` flies the mission
(default: the box) over both protocols and writes ``DIR/dbc_vs_dronecan.json``: each run's waypoints
reached and duration, and the largest and RMS position gap between the two trajectories [m].
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def compare_protocols(mission: str | Path, out: Path) -> dict:
    """The mission over the DBC commands and over DroneCAN, and the gap between the two (module docstring)."""
    import csv

    from .sil import run_sil

    out = Path(out)
    runs, rows = {}, {}
    for protocol in ("dbc", "dronecan"):
        res = run_sil(mission=mission, out=out / protocol, plot=False, can_protocol=protocol)
        runs[protocol] = {k: res.summary.get(k) for k in ("mission_reached_seqs", "mission_complete", "duration_s",
                                                          "final_position_error_m", "daemon_exit_code")}
        with open(out / protocol / "timeseries.csv") as fh:
            rows[protocol] = [tuple(float(r[k]) for k in ("x", "y", "z")) for r in csv.DictReader(fh)]
    n = min(len(rows["dbc"]), len(rows["dronecan"]))
    gaps = [math.dist(a, b) for a, b in zip(rows["dbc"][:n], rows["dronecan"][:n])]
    result = {"runs": runs, "samples": n, "max_gap_m": max(gaps, default=math.nan),
              "rms_gap_m": math.sqrt(sum(g * g for g in gaps) / n) if n else math.nan}
    (out / "dbc_vs_dronecan.json").write_text(json.dumps(result, indent=2), encoding="utf-8")
    return result


def main(argv: list[str] | None = None) -> int:
    here = Path(__file__).resolve().parents[2]
    ap = argparse.ArgumentParser(prog="python -m autopilot.sim.sil_dronecan_compare",
                                 description="a mission over the DBC commands and over DroneCAN, compared")
    ap.add_argument("--mission", default=str(here / "mission" / "examples" / "box.yaml"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    result = compare_protocols(args.mission, Path(args.out))
    print(json.dumps(result, indent=2))
    same = result["runs"]["dbc"]["mission_reached_seqs"] == result["runs"]["dronecan"]["mission_reached_seqs"]
    return 0 if same and result["runs"]["dronecan"]["mission_complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
