"""Machine description shared by the benchmarks (and their percentile, from :mod:`autopilot.stats`)."""

from __future__ import annotations

import os
import platform

from autopilot.stats import percentile  # noqa: F401 - the benchmarks' percentile (re-exported)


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


