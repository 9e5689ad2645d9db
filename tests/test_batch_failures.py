"""A failing run in a batch is recorded as that run's failure, with the scalar harness's error,
and the other runs of the batch fly on, unchanged."""

from __future__ import annotations

import math
from dataclasses import replace

from autopilot.campaign.fly import METRICS, fly_chunk, fly_run
from autopilot.campaign.spec import spec_from_dict
from autopilot.core.controller import ControllerInputError
from autopilot.sim import batch
from autopilot.sim.harness import run_scenario
from autopilot.sim.scenarios import get_scenario

#: columns that say which loop flew a row, not what the flight did
LOOP_COLUMNS = ("simulator", "steps_in_python")


def test_a_run_whose_controller_raises_fails_alone_with_the_harness_error():
    paper = get_scenario("paper")
    nan_start = replace(paper, vehicle_initial_state=(30.0, 90.0, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0, 0.0))
    runs = [dict(scenario=paper, duration=3.0, estimate_factor=0.6), dict(scenario=nan_start, duration=3.0),
            dict(scenario=paper, duration=3.0, estimate_factor=1.4)]
    outcomes, _ = batch.fly([batch.prepare(**r) for r in runs])
    assert [o.failed for o in outcomes] == [False, True, False]
    assert isinstance(outcomes[1].error, ControllerInputError) and "state.u" in str(outcomes[1].error)
    for r, o in zip(runs[::2], outcomes[::2]):
        scalar = run_scenario(**r, simulator="scalar").summary
        assert {k: o.summary[k] for k in METRICS if k not in LOOP_COLUMNS} == \
            {k: scalar[k] for k in METRICS if k not in LOOP_COLUMNS}


def test_a_campaign_chunk_with_nan_parameters_records_them_and_flies_the_others():
    spec = spec_from_dict({"runs": 8, "seed": 3, "scenario": "paper", "duration_s": 3.0, "name": "nan",
                           "controller": {"actuator_aware": "off"},
                           "inputs": {"estimate_factor": {"uniform": [0.5, 1.5]},
                                      "plant_factors": {"G": {"choice": [1.0, float("nan")]}}}})
    rows = fly_chunk(spec, list(range(spec.runs)))
    failed = [r for r in rows if r["failure"]]
    flown = [r for r in rows if not r["failure"]]
    assert failed and flown
    assert all("G" in r["failure"] and r["simulator"] == "scalar" and not r["converged"] for r in failed)
    assert all(r["simulator"] == "batch" and r["final_position_error_m"] > 0 for r in flown)
    for r in rows:
        assert {k: v for k, v in r.items() if k not in LOOP_COLUMNS} == \
            {k: v for k, v in fly_run(spec, r["run_id"]).items() if k not in LOOP_COLUMNS}
