"""The compiled law's own pieces (autopilot/core/law): the thrusters' lag model of the pre-filter,
the fix it makes in closed loop, and the cache that must not hold stale code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import numba_cache
from autopilot.campaign.fly import run_arguments
from autopilot.campaign.spec import load_spec
from autopilot.core.controller import ControllerGains
from autopilot.core.law import step as tick
from autopilot.sim.harness import run_scenario

SHIPPED_STUDY = "autopilot/campaign/examples/robustness_shipped_10k.yaml"


@pytest.mark.parametrize("lag_s", [0.05, 0.1, 0.7])
def test_lagged_forces_are_the_exact_first_order_response(lag_s):
    """Mean over the tick and value at its end, against a fine integration of f' = (cmd - f) / T."""
    dt, cmd, f0 = 0.01, np.array([1000.0, -200.0, 50.0]), np.array([-300.0, 100.0, 0.0])
    mem = np.zeros(tick.N_MEM)
    mem[tick.MEM_APPLIED:tick.MEM_APPLIED + 3] = cmd
    mem[tick.MEM_FORCE:tick.MEM_FORCE + 3] = f0
    mean = np.array(tick.lagged_forces(mem, lag_s, dt))
    n = 20000
    f, acc = f0.copy(), np.zeros(3)
    for _ in range(n):  # midpoint sums of the exact flow
        h = dt / n
        acc += (f + (cmd - f) * (1 - math.exp(-h / 2 / lag_s))) * h
        f = f + (cmd - f) * (1 - math.exp(-h / lag_s))
    assert np.allclose(mean, acc / dt, rtol=1e-7, atol=1e-6)
    assert np.allclose(mem[tick.MEM_FORCE:tick.MEM_FORCE + 3], f, rtol=1e-9, atol=1e-9)
    mem2 = mem.copy()
    assert tick.lagged_forces(mem2, 0.0, dt) == tuple(cmd)  # no lag: the commands themselves


def test_the_prefilter_that_knows_the_thrusters_lag_keeps_the_vehicle_on_track():
    """Run 103 of the shipped study (0.1 s thruster lag, a lighter true vehicle): with the lag
    unmodelled the pitch loop diverges and the vehicle falls hundreds of metres behind; with it
    modelled, the run converges as the others do."""
    spec = load_spec(SHIPPED_STUDY)
    args = run_arguments(spec, 103)
    finals = {}
    for lag in (0.0, 0.1):
        args["gains"] = ControllerGains(nav_filter_bw=4.0, actuator_lag_s=lag)
        res = run_scenario(**args, record_estimates=False)
        finals[lag] = res.summary["final_position_error_m"]
    assert finals[0.0] > 50.0 and finals[0.1] < 0.3, finals


def _fake_tree(tmp_path, monkeypatch):
    law, batch = tmp_path / "law", tmp_path / "batch"
    for d in (law, batch):
        (d / "__pycache__").mkdir(parents=True)
        (d / "m.py").write_text("x = 1\n")
        (d / "__pycache__" / "m.f-1.py311.nbi").write_text("index")
    monkeypatch.setattr(numba_cache, "COMPILED_DIRS", (law, batch))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    return law, batch


def test_an_edit_of_one_compiled_file_drops_every_cached_index(tmp_path, monkeypatch):
    law, batch = _fake_tree(tmp_path, monkeypatch)
    assert numba_cache.invalidate_if_stale()  # no stamp: the cache's origin is unknown, dropped
    for d in (law, batch):
        (d / "__pycache__" / "m.f-1.py311.nbi").write_text("index")
    assert not numba_cache.invalidate_if_stale()  # the same sources: kept
    assert (batch / "__pycache__" / "m.f-1.py311.nbi").exists()
    (law / "m.py").write_text("x = 2\n")  # an edit in one folder ...
    assert numba_cache.invalidate_if_stale()
    assert not (batch / "__pycache__" / "m.f-1.py311.nbi").exists()  # ... drops the other's too


def test_a_fresh_tree_stamps_its_cache_without_dropping_anything(tmp_path, monkeypatch):
    law, batch = _fake_tree(tmp_path, monkeypatch)
    for d in (law, batch):
        (d / "__pycache__" / "m.f-1.py311.nbi").unlink()
    assert not numba_cache.invalidate_if_stale()
    assert (law / "__pycache__" / numba_cache.FINGERPRINT_FILE).read_text() == numba_cache.fingerprint()
