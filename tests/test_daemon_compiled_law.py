"""The compiled law at the daemon's start: the cache can live in the state dir, and
``auv-autopilot --precompile`` fills it (a real process, a real numba cache)."""

from __future__ import annotations

import os
import subprocess
import sys

from autopilot.daemon import compiled_law


def test_precompile_fills_the_cache_it_names(tmp_path):
    cache = tmp_path / "cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-m", "autopilot", "--precompile"], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "compiled control law ready in" in out.stdout and str(cache) in out.stdout
    cached = list(cache.rglob("*.nbc"))
    assert any("torque" in p.name for p in cached), sorted(p.name for p in cached)


def test_a_read_only_package_caches_in_the_state_dir(tmp_path, monkeypatch):
    # root may write anywhere, so the read-only install is simulated at the one check that asks
    monkeypatch.delenv(compiled_law.CACHE_ENV, raising=False)
    monkeypatch.setattr(compiled_law.os, "access", lambda path, mode: False)
    chosen = compiled_law.use_state_dir_cache(tmp_path / "state")
    assert chosen == tmp_path / "state" / "numba-cache" and chosen.is_dir()
    assert os.environ[compiled_law.CACHE_ENV] == str(chosen)


def test_a_writable_package_keeps_numbas_default(monkeypatch, tmp_path):
    monkeypatch.delenv(compiled_law.CACHE_ENV, raising=False)
    assert compiled_law.use_state_dir_cache(tmp_path) is None
    assert compiled_law.CACHE_ENV not in os.environ


FLY_AFTER_WARM_UP = """
import dataclasses, sys
from numba.core.registry import CPUDispatcher
import autopilot.core.law as law_pkg
from autopilot.core.law import allocation, kinematics, numerics, plant, step, torque
from autopilot.daemon.compiled_law import warm_up
from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import GroundInputs, Pilot, Request
from autopilot.world.scenarios import get_scenario

warm_up()
dispatchers = [f for m in (allocation, kinematics, numerics, plant, step, torque) for f in vars(m).values()
               if isinstance(f, CPUDispatcher)]
before = {f.__name__: len(f.signatures) for f in dispatchers}
for scenario in ("line", None):  # a reference scenario, and the waypoint guidance's hold
    cfg = dataclasses.replace(load_config(), reference_scenario=scenario)
    pilot, state = Pilot(cfg), get_scenario("line").vehicle_initial_state
    for k in range(20):
        requests = [Request("arm")] + ([Request("start")] if scenario else []) if k == 0 else ()
        out = pilot.tick(0.01 * k, (state[0] + 0.01 * k,) + tuple(state[1:]), 0.0, GroundInputs(), requests)
    assert out.armed and any(out.tau), out
after = {f.__name__: len(f.signatures) for f in dispatchers}
print({n: (before[n], after[n]) for n in before if after[n] != before[n]})
"""


def test_a_flight_after_the_warm_up_compiles_nothing():
    """Every compiled function the ticks call (controller, allocation, reference generator) was
    compiled or loaded by the warm-up: arming and flying add no signature (a fresh process, since
    other tests compile these functions too)."""
    out = subprocess.run([sys.executable, "-c", FLY_AFTER_WARM_UP], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "{}", out.stdout
