"""Small statistics shared by the daemon's loop statistics, the simulators and the benchmarks. Pure."""

from __future__ import annotations

import math


def percentile(values, q: float) -> float:
    """The ``q``-th percentile (``q`` in 0-100) by nearest rank: the smallest sample with at least
    q % of the samples at or below it (so p100 is the maximum, p50 of 1..4 is 2); NaN if empty.
    ``values`` need not be sorted. The one percentile of every benchmark and loop statistic."""
    data = sorted(values)
    if not data:
        return float("nan")
    k = min(len(data) - 1, max(0, math.ceil(q / 100.0 * len(data)) - 1))
    return data[k]
