"""``auv-bench SUBJECT [--json] ...``: benchmarks, one module per subject.

Subjects: controller, fmu, can, mavlink, loop, sil, ocean, campaign, pid. Each prints a table with the machine noted, or one JSON
object with ``--json``. These machines are shared and noisy: read medians and ratios.
"""

from __future__ import annotations

import importlib
import sys

SUBJECTS = {
    "controller": "cost of one saturated controller step (adaptation and derivatives included)",
    "fmu": "fmpy set-inputs + doStep + get-outputs, closed-loop real-time factor",
    "can": "CAN codec cost and nav-in to commands-out round trip",
    "mavlink": "mission upload/download time over UDP loopback",
    "loop": "daemon loop jitter and overruns, with and without CPU load",
    "sil": "lock-step software-in-the-loop speed over the hub, and where one tick goes",
    "ocean": "tracking under currents, actuator limits and navigation noise (issue 11's tables)",
    "campaign": "batched closed-loop simulator: runs/s and real-time factor per core, 1 and 2 Dask workers",
    "pid": "the PID baseline beside the adaptive law on the paper vehicle (docs/pid.md's table)",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in SUBJECTS:
        print("usage: auv-bench SUBJECT [--json] [options]\n\nsubjects:")
        for name, what in SUBJECTS.items():
            print(f"  {name:<11} {what}")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    module = importlib.import_module(f"autopilot.benchmarks.{argv[0]}")
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
