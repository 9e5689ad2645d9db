"""``auv-campaign run SPEC --loop daemon --sample K``: K of a campaign's runs flown by the real daemon.

Each sampled run is flown in lock-step software in the loop (:func:`autopilot.sim.sil.run_sil`:
the daemon process, the plant FMU, the CAN hub) with that run's inputs: the true plant's factors
and the start (offset, heading error) for the FMU; the common initial estimate factor, the
controller kind, gains, current compensation and actuator awareness for the daemon's config; the
current for the FMU; the navigation errors with the run's own seed for what the daemon is told.
The same run is flown in-process (:func:`autopilot.campaign.fly.run_arguments`, the harness the
campaign's scalar path uses) with the plant FMU, so the two differ only by the loop: the CAN
encoding, the daemon's allocation, its own process. ``DIR/sil_sample.json`` holds both rows of
each run, the metric differences, the largest of each metric over the sample and the largest
position gap over time; and, per run, the campaign's own row (``DIR/results.parquet`` when DIR
holds the campaign flown, else flown now; with the campaign's plant, python by default) and the
SIL's difference to it.

The runs are drawn deterministically from the campaign seed (the same K for the same spec), among
the runs the daemon can fly. What the SIL cannot take:

* per-estimate initial factors (``inputs.estimate_factors``): the daemon's config has one common
  ``controller.estimate_factor``; such a campaign is refused;
* runs with ``actuator_limits`` false: the daemon always allocates within the actuator limits;
  those runs are left out of the draw (counted in the JSON), and a campaign with none left is refused.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

from autopilot.core.params import ConfigError

from .fly import FLIGHT_METRICS, METRICS, run_arguments, row_metrics
from .spec import GROUP_INPUTS, CampaignSpec

#: the file written in the campaign directory
RESULT_FILE = "sil_sample.json"


def check_flyable(spec: CampaignSpec) -> None:
    """Refuse a campaign whose every run has an input the SIL cannot take (naming the input)."""
    prefix = GROUP_INPUTS["estimate_factors"][1]
    per_estimate = sorted(k for k in spec.inputs if k.startswith(prefix))
    if per_estimate:
        raise ConfigError(f"--loop daemon: inputs.estimate_factors ({per_estimate[0]}, ...): the daemon takes one "
                          "common controller.estimate_factor, not one per estimate")


def flyable(inputs: dict[str, Any]) -> bool:
    """The run's sampled inputs are ones the SIL takes (actuator limits on)."""
    return bool(inputs.get("actuator_limits", True))


def draw(spec: CampaignSpec, k: int) -> tuple[list[int], int]:
    """``k`` run ids drawn from the campaign seed alone among the flyable runs (sorted), and how many
    runs were passed over as not flyable on the way."""
    if k < 1:
        raise ConfigError(f"--sample: must be >= 1, got {k}")
    order = list(range(spec.runs))
    random.Random(spec.seed).shuffle(order)
    chosen, skipped = [], 0
    for run_id in order:
        if len(chosen) == k:
            break
        if flyable(spec.sample(run_id)):
            chosen.append(run_id)
        else:
            skipped += 1
    if not chosen:
        raise ConfigError("--loop daemon: every run of the campaign has actuator_limits false, which the daemon "
                          "cannot fly (it always allocates within the actuator limits)")
    return sorted(chosen), skipped


def sil_arguments(spec: CampaignSpec, args: dict[str, Any]) -> dict[str, Any]:
    """``run_sil``'s keyword arguments for a run's ``run_scenario`` arguments (``fly.run_arguments``): the
    campaign's scenario (a name or a scenario file, which the daemon loads too) or mission (uploaded to the
    daemon, which flies it with its own waypoint guidance) with the run's plant and start."""
    sc = args["scenario"]
    overrides = {"controller.current_compensation": bool(args["current_compensation"]),
                 "controller.actuator_aware": bool(args["actuator_aware"])}
    if args["gains"] is not None:
        from dataclasses import asdict

        overrides["controller.gains"] = asdict(args["gains"])  # all of them, as in-process
    where = ({"mission": spec.mission, "stop_at_mission_end": False} if spec.mission is not None
             else {"scenario": spec.scenario or "paper"})  # a mission flies the whole duration, as in-process
    return {**where, "controller": args["controller"], "rate_hz": args["rate_hz"],
            "duration": args["duration"] or sc.duration_s, "estimate_factor": args["estimate_factor"], "current": args["current"],
            "nav_errors": args["nav_errors"], "true_plant": sc.plant, "initial_state": sc.vehicle_initial_state,
            "overrides": overrides}


def metric_differences(a: dict[str, Any], b: dict[str, Any], relative: bool = False) -> dict[str, float | None]:
    """|a - b| per float metric (``relative``: over the larger magnitude, 0 when both are 0); a
    settle time reached in one loop and not the other is inf; None when neither has the figure."""
    out: dict[str, float | None] = {}
    for k in FLIGHT_METRICS:
        x, y = a.get(k), b.get(k)
        if x is None and y is None:
            out[k] = None
        elif x is None or y is None:
            out[k] = math.inf
        else:
            scale = max(abs(x), abs(y)) if relative else 1.0
            out[k] = abs(x - y) / scale if scale > 0 else 0.0
    return out


def campaign_row(spec: CampaignSpec, out: Path, run_id: int) -> tuple[dict[str, Any], str]:
    """The campaign's own row of ``run_id`` (its plant, python or FMU): from ``out/results.parquet`` when
    ``out`` holds this campaign flown, else flown now by :func:`.fly.fly_run`; and where it came from."""
    from .fly import fly_run
    from .results import RESULTS_FILE, load_dir_spec, read_results

    if (out / RESULTS_FILE).exists() and load_dir_spec(out).identity() == spec.identity():
        for row in read_results(out).to_pylist():
            if row["run_id"] == run_id:
                return row, RESULTS_FILE
    return fly_run(spec, run_id), "fly_run"


def fly_pair(spec: CampaignSpec, run_id: int, campaign_dir: Path) -> dict[str, Any]:
    """One sampled run in SIL and in-process (the plant FMU both): both rows, their differences, the gap;
    and the difference to the campaign's own row (``campaign_row``)."""
    from autopilot.sim.harness import run_scenario
    from autopilot.sim.sil import run_sil

    args = run_arguments(spec, run_id)  # raises on an impossible input, as in the campaign
    ref = run_scenario(**(args | {"plant": "fmu"}), record_estimates=True)
    run_dir = campaign_dir / "sil" / f"run_{run_id}"
    sil = run_sil(out=run_dir, plot=False, **sil_arguments(spec, run_arguments(spec, run_id)))
    rows = _positions(run_dir / "timeseries.csv")
    gap = max((math.dist(p, s[:3]) for p, s in zip(rows, ref.states)), default=math.inf)
    a, b = row_metrics(sil.summary, spec), row_metrics(ref.summary, spec)
    own, source = campaign_row(spec, campaign_dir, run_id)
    return {"run_id": run_id, "seed": spec.run_seed(run_id), "inputs": spec.sample(run_id), "sil": a,
            "in_process": b, "difference": metric_differences(a, b),
            "relative_difference": metric_differences(a, b, relative=True), "max_position_gap_m": gap,
            "ticks": {"sil": len(rows), "in_process": len(ref.states)}, "sil_ok": sil.ok,
            "campaign_row": {"source": source, "plant": spec.plant, **{k: own[k] for k in (*METRICS, "converged")}},
            "difference_to_campaign_row": metric_differences(a, own)}


def _positions(path: Path) -> list[tuple[float, float, float]]:
    import csv

    with open(path, encoding="utf-8") as fh:
        return [(float(r["x"]), float(r["y"]), float(r["z"])) for r in csv.DictReader(fh)]


def run_sample(spec: CampaignSpec, k: int, out: Path, progress=print) -> dict[str, Any]:
    """Fly the sample, write ``out/sil_sample.json`` and return what it holds."""
    check_flyable(spec)
    ids, skipped = draw(spec, k)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for n, run_id in enumerate(ids, 1):
        runs.append(fly_pair(spec, run_id, out))
        progress(f"SIL sample {n}/{len(ids)}: run {run_id}, position gap {runs[-1]['max_position_gap_m']:.3g} m")
    largest = {}
    for m in FLIGHT_METRICS:
        values = [(r["difference"][m], r["relative_difference"][m], r["run_id"]) for r in runs
                  if r["difference"][m] is not None]
        largest[m] = None if not values else dict(zip(("difference", "relative_difference", "run_id"), max(values)))
    result = {"campaign": spec.name, "seed": spec.seed, "runs_in_campaign": spec.runs, "sample": ids,
              "passed_over_not_flyable": skipped, "plant": "fmu (both loops)",
              "max_metric_difference": largest,
              "max_position_gap_m": max(r["max_position_gap_m"] for r in runs),
              "converged_agree": all(r["sil"]["converged"] == r["in_process"]["converged"] for r in runs),
              "runs": runs}
    (out / RESULT_FILE).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result

