#!/usr/bin/env python3
"""Run a command where a kernel SocketCAN ``vcan0`` exists: on the host, or inside a guest kernel.

    python tools/kernel_can_run.py [--timeout S] [--route native|uml|qemu] -- CMD ARGS...

The host kernels of our development and CI machines have no CAN, so the tests that need a real
``vcan0`` run inside a guest. The runner probes each route in turn (``tools/kernel_can/routes.py``:
native, User-Mode Linux, QEMU), prints one line per route saying whether it was chosen or why
not, and runs CMD with the first that works. ``--route`` or ``AUV_KERNEL_CAN_ROUTE`` forces one
route: if it does not work the runner fails rather than falls back.

Exit status: CMD's own; 124 on timeout; 125 if the guest failed before CMD finished; 3 if no
route works here (the reasons are printed). Inside a guest ``AUV_REQUIRE_VCAN=1`` is set, so a
test that finds no ``vcan0`` fails instead of skipping.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kernel_can.qemu import QemuRoute  # noqa: E402
from kernel_can.routes import ROUTE_ENV, NativeRoute, Route, choose_route  # noqa: E402
from kernel_can.uml import UmlRoute  # noqa: E402

RC_NO_ROUTE = 3


def all_routes(python: str) -> list[Route]:
    """The routes in the order they are tried; ``python`` runs the guests' floating-point check."""
    return [NativeRoute(), UmlRoute(python), QemuRoute(python)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="kernel_can_run.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=400.0, help="seconds before the command is killed (default 400)")
    ap.add_argument("--route", choices=("native", "uml", "qemu"), default=os.environ.get(ROUTE_ENV) or None,
                    help=f"force one route (default: ${ROUTE_ENV}, else the first that works)")
    ap.add_argument("--python", default=sys.executable, help="the Python the guest's checks run with")
    ap.add_argument("cmd", nargs=argparse.REMAINDER, help="-- CMD ARGS...")
    args = ap.parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        ap.error("no command given (use: -- CMD ARGS...)")
    choice = choose_route(all_routes(args.python), args.route)
    for line in choice.lines:
        print(f"kernel_can: {line}", flush=True)
    if choice.route is None:
        print("kernel_can: no route gives a kernel vcan0 here; the vcan tests did not run", file=sys.stderr)
        return RC_NO_ROUTE
    return choice.route.run(cmd, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
