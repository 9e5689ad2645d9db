"""The compiled kernels are cached on disk (numba ``cache=True``): a new process, a Dask worker
for instance, loads them instead of compiling, and batches of any size reuse one compilation."""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = """
import json
from autopilot.sim import batch
from autopilot.sim.batch import closed_loop
for n in (1, 3):  # two chunks of different sizes: one signature, compiled (or loaded) once
    batch.fly([batch.prepare("paper", duration=0.05, estimate_factor=0.5 + 0.1 * i) for i in range(n)])
stats = closed_loop.advance.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                  "signatures": len(closed_loop.advance.signatures)}))
"""


def probe(cache_dir) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_new_process_loads_the_kernels_from_the_cache_instead_of_compiling(tmp_path):
    first = probe(tmp_path)
    assert first == {"hits": 0, "misses": 1, "signatures": 1}  # a clean cache: compiled once, for both batches
    assert list(tmp_path.rglob("*.nbi")) and list(tmp_path.rglob("*.nbc"))
    second = probe(tmp_path)
    assert second == {"hits": 1, "misses": 0, "signatures": 1}
