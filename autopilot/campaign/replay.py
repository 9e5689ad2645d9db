"""``auv-campaign replay DIR RUN_ID``: one campaign run re-flown alone through the auv-sim harness."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from autopilot.core.params import ConfigError
from autopilot.sim.cli import write_outputs
from autopilot.sim.harness import SimResult, run_scenario

from .fly import FLIGHT_METRICS, METRICS, failed_metrics, row_metrics, run_arguments
from .results import load_dir_spec, read_results
from .spec import CampaignSpec


def fly_again(spec: CampaignSpec, run_id: int) -> SimResult:
    """The run ``run_id`` of ``spec`` with its whole time series (the campaign's arguments)."""
    check_run_id(spec, run_id)
    return run_scenario(**run_arguments(spec, run_id), record_estimates=True)


def check_run_id(spec: CampaignSpec, run_id: int) -> None:
    if not 0 <= run_id < spec.runs:
        raise ConfigError(f"RUN_ID: expected 0 .. {spec.runs - 1}, got {run_id}")


def replay(campaign_dir: Path, run_id: int, out: Path, plot: bool = True) -> dict[str, Any]:
    """Re-fly ``run_id``; write summary.json, timeseries.csv and plots to ``out``; return a comparison
    ``{"metrics": ..., "row": ..., "mismatched": [metric names]}`` against the campaign's row."""
    spec = load_dir_spec(campaign_dir)
    out.mkdir(parents=True, exist_ok=True)
    origin = {"dir": str(campaign_dir), "run_id": run_id, "seed": spec.run_seed(run_id)}
    check_run_id(spec, run_id)
    try:
        res = fly_again(spec, run_id)
    except Exception as exc:  # noqa: BLE001 - the run failed in the campaign the same way: show it
        metrics = failed_metrics(exc)
    else:
        res.summary["campaign"] = origin
        write_outputs(res.summary, res, out, plot=plot)
        metrics = row_metrics(res.summary, spec)
    if metrics["failure"] and not (out / "summary.json").exists():
        (out / "summary.json").write_text(json.dumps({"campaign": origin, **metrics}, indent=2) + "\n", encoding="utf-8")
    row = campaign_row(campaign_dir, run_id)
    mismatched = [] if row is None else [k for k in (*FLIGHT_METRICS, "converged", "failure")
                                         if not same(metrics[k], row.get(k))]
    return {"metrics": metrics, "row": row, "mismatched": mismatched}


def campaign_row(campaign_dir: Path, run_id: int) -> dict[str, Any] | None:
    try:
        rows = read_results(campaign_dir).to_pylist()
    except ConfigError:
        return None
    return next((r for r in rows if r["run_id"] == run_id), None)


def same(a, b) -> bool:
    """Equal, bit for bit (NaN equals NaN; None equals None)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
