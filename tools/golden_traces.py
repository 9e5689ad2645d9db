"""Golden traces of the closed loop: record them, or compare a fresh flight with them.

Each case is one in-process run flown by the per-step loop (``run_scenario(simulator="scalar")``,
the path the daemon's tick takes). A trace file ``tests/data/golden/<case>.npz`` holds:

* ``sha256_<series>``: a SHA-256 of the whole series' float64 bytes (every step), for each of
  ``state``, ``ref``, ``tau``, ``applied``, ``estimates`` (the 22 ratios) and ``current`` (the
  current estimate, where the case compensates a current);
* ``every``: the decimation, and ``<series>``: every ``every``-th row of each series, so that a
  trace that no longer matches says by how much (``largest_difference``);
* ``summary_json``: the run's summary without its wall-clock entries (a check compares the
  recorded entries; entries added to the summary since are not a difference).

Bit for bit is the rule: a change of the law that is not meant to change the numbers must keep
every hash. Where a change is deliberate, re-record (``python tools/golden_traces.py record``)
and give the largest difference and the reason in the commit.

    python tools/golden_traces.py record [CASE ...]   # write tests/data/golden/
    python tools/golden_traces.py check [CASE ...]    # compare, print the largest differences
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "golden"
EVERY = 25  #: the decimation of the stored rows (the hashes cover every step)
SERIES = ("state", "ref", "tau", "applied", "estimates", "current")
#: summary entries that depend on the machine, not on the numbers
_WALL_KEYS = ("wall_time_s", "realtime_factor", "steps_per_second")
#: summary entries that say which loop flew the run, not what the law did
_LOOP_KEYS = ("simulator", "steps_in_python")


def _cases(simulator: str = "scalar") -> dict[str, Callable[[], Any]]:
    from autopilot.core.controller import ControllerGains
    from autopilot.sim.harness import run_scenario
    from autopilot.sim.navigation_errors import NavigationErrors, load_model
    from autopilot.sim.ocean import Current, CurrentVariation
    from plant_fmu.plant import ThrusterDynamics

    def nav(seed: int) -> NavigationErrors:
        return NavigationErrors(load_model("default"), seed=seed)

    def scalar(scenario: str, **kw: Any):
        return lambda: run_scenario(scenario, simulator=simulator, **kw)

    shipped_gains = ControllerGains(nav_filter_bw=4.0)
    return {
        # the paper's figures (spec G): 250 s each
        "paper": scalar("paper"),
        "paper_ud5": scalar("paper_ud5"),
        "helix_offset": scalar("helix_offset"),
        "box_mission": scalar("box_mission"),
        # the extensions, 100 s each
        "current_compensation": scalar("paper", duration=100.0, current=Current(0.3, 45.0),
                                       current_compensation=True),
        "nav_noise": scalar("paper", duration=100.0, nav_errors=nav(7)),
        "estimates_2x_limits": scalar("paper", duration=100.0, estimate_factor=2.0, actuator_limits=True),
        # the controller the daemon ships: pre-filter, current compensation, actuator-aware levels,
        # freeze and steering priority; nav errors, limits, thruster lag, a slowly varying current
        "shipped": scalar("paper", duration=100.0, estimate_factor=1.6, gains=shipped_gains,
                          current=Current(0.25, 120.0, CurrentVariation(120.0, 0.05, 20.0)),
                          current_compensation=True, actuator_limits=True, nav_errors=nav(3),
                          thrusters=ThrusterDynamics(0.1, (0.0, 0.0, 0.0))),
    }


def case_names() -> list[str]:
    return list(_cases())


def fly(case: str, simulator: str = "scalar") -> dict[str, np.ndarray]:
    """Fly ``case`` and return its full series (float64 arrays, one row per control step);
    ``simulator="auto"``: by the batched loop where it covers the case (the harness's option)."""
    res = _cases(simulator)[case]()
    series = {
        "state": np.asarray(res.states, dtype=np.float64),
        "ref": np.asarray(res.refs, dtype=np.float64),
        "tau": np.asarray(res.taus, dtype=np.float64),
        "applied": np.asarray(res.applied, dtype=np.float64),
        "estimates": np.asarray(res.ratios, dtype=np.float64),
        "current": np.asarray(res.current_estimates, dtype=np.float64).reshape(-1, 3),
    }
    summary = {k: v for k, v in res.summary.items() if k not in _WALL_KEYS + _LOOP_KEYS}
    series["summary_json"] = np.array(json.dumps(summary, sort_keys=True, default=str))
    return series


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def record(case: str) -> Path:
    series = fly(case)
    data: dict[str, Any] = {"every": np.array(EVERY), "summary_json": series["summary_json"]}
    for name in SERIES:
        data[f"sha256_{name}"] = np.array(_digest(series[name]))
        data[name] = series[name][::EVERY]
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    path = GOLDEN_DIR / f"{case}.npz"
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    path.write_bytes(buf.getvalue())
    return path


def load(case: str) -> dict[str, np.ndarray]:
    with np.load(GOLDEN_DIR / f"{case}.npz") as f:
        return {k: f[k] for k in f.files}


def compare(case: str, series: dict[str, np.ndarray] | None = None, simulator: str = "scalar") -> dict[str, Any]:
    """``{"equal": bool, "mismatched": [series...], "largest_difference": {series: float}}``; the
    differences are taken over the stored (decimated) rows."""
    gold = load(case)
    series = fly(case, simulator) if series is None else series
    mismatched, largest = [], {}
    for name in SERIES:
        if _digest(series[name]) != str(gold[f"sha256_{name}"]):
            mismatched.append(name)
            every = int(gold["every"])
            new, old = series[name][::every], gold[name]
            largest[name] = (float(np.max(np.abs(new - old))) if new.shape == old.shape
                             else f"shape {new.shape} != {old.shape}")
    # every recorded summary entry unchanged (entries added since are new figures, not changed ones)
    new_summary, old_summary = json.loads(str(series["summary_json"])), json.loads(str(gold["summary_json"]))
    if any(new_summary.get(k, "<missing>") != v for k, v in old_summary.items() if k not in _LOOP_KEYS):
        mismatched.append("summary")
    return {"equal": not mismatched, "mismatched": mismatched, "largest_difference": largest}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("record", "check"))
    ap.add_argument("cases", nargs="*", help=f"default: all ({', '.join(case_names())})")
    args = ap.parse_args(argv)
    cases = args.cases or case_names()
    unknown = sorted(set(cases) - set(case_names()))
    if unknown:
        ap.error(f"unknown case {unknown[0]!r} (known: {', '.join(case_names())})")
    bad = 0
    for case in cases:
        if args.action == "record":
            print(f"{case}: wrote {record(case)}")
            continue
        result = compare(case)
        bad += not result["equal"]
        print(f"{case}: {'bit-identical' if result['equal'] else 'DIFFERS ' + json.dumps(result)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
