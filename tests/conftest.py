"""Suite-wide test order: the files marked ``slow`` (long closed-loop runs in software in the loop)
start first. tools/test.sh runs the suite on pytest-xdist workers (``--dist loadfile``), which take
files in collection order; started last, the 2-minute SIL survey would keep one worker busy alone
while the other sits idle."""

from __future__ import annotations


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: 0 if item.get_closest_marker("slow") else 1)  # stable: the rest keep their order
