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
