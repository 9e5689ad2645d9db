"""Machine description and percentile helpers shared by the benchmarks."""

from __future__ import annotations

import math
import os
import platform


def machine_info() -> dict[str, str | int]:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count() or 0, "python": platform.python_version(),
            "platform": platform.platform()}


def machine_line() -> str:
    m = machine_info()
    return f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['platform']}"


def percentile(values, q: float) -> float:
    """The ``q``-th percentile (``q`` in 0-100) by nearest rank: the smallest sample with at least
    q % of the samples at or below it (so p100 is the maximum, p50 of 1..4 is 2); NaN if empty.
    ``values`` need not be sorted. The one percentile of every benchmark."""
    data = sorted(values)
    if not data:
        return float("nan")
    k = min(len(data) - 1, max(0, math.ceil(q / 100.0 * len(data)) - 1))
    return data[k]
