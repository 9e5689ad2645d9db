"""Golden traces: every recorded closed-loop run, flown again, is bit-identical to its record.

The records (``tests/data/golden/``, written by ``tools/golden_traces.py record``) were taken from
the per-step Python loop before the control law was compiled; every migration step must keep
them. A failure names the series that moved and its largest difference.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("golden_traces", REPO / "tools" / "golden_traces.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)


@pytest.mark.parametrize("case", golden.case_names())
@pytest.mark.parametrize("simulator", ["scalar", "auto"])
def test_flight_is_bit_identical_to_its_golden_trace(case, simulator):
    """Both loops: the harness's per-step loop, and the batched loop where it covers the case
    (all but the box mission's waypoint guidance), which calls the same compiled law."""
    result = golden.compare(case, simulator=simulator)
    assert result["equal"], f"{case}: {json.dumps(result)}"


def test_the_paper_figures_are_in_the_golden_record():
    """The paper scenario's recorded summary holds the spec's figures (spec G)."""
    summary = json.loads(str(golden.load("paper")["summary_json"]))
    assert summary["settle_time_1m_s"] == 43.63
    assert round(summary["final_position_error_m"] * 1000.0, 2) == 8.65


def test_a_changed_trace_is_caught_and_measured():
    """The comparison is not vacuous: one float moved by one ulp in one step is a mismatch."""
    series = golden.fly("estimates_2x_limits")
    series["tau"] = series["tau"].copy()
    step = 10 * golden.EVERY  # a stored row, so the difference is measured too
    series["tau"][step, 1] = np.nextafter(series["tau"][step, 1], np.inf)
    result = golden.compare("estimates_2x_limits", series)
    assert not result["equal"]
    assert result["mismatched"] == ["tau"]
    assert 0.0 < result["largest_difference"]["tau"] < 1e-9
