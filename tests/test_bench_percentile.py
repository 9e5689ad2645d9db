"""The one percentile every benchmark reports with (nearest rank)."""

import math

from autopilot.benchmarks.machine import percentile


def test_nearest_rank_on_unsorted_samples():
    samples = [4.0, 1.0, 3.0, 2.0]
    assert percentile(samples, 50) == 2.0            # smallest with at least half at or below it
    assert percentile(samples, 51) == 3.0
    assert percentile(samples, 100) == 4.0 and percentile(samples, 0) == 1.0
    assert percentile(list(range(1, 101)), 99) == 99  # p99 of 1..100 is a sample, never interpolated


def test_empty_is_nan():
    assert math.isnan(percentile([], 50))
