"""A second process on the bus, for integration tests and manual checks.

``python -m autopilot.links.can.peer autopilot --bus '{"interface": "socketcan", "channel": "vcan0"}'``
runs a :class:`~autopilot.links.can.link.CanVehicleLink` (``--protocol dronecan``: the DroneCAN
actuator link, answering with a RawCommand) that answers every valid nav group with
a command group echoing its tick (thrusts computed from the state by :func:`reference_thrusts`,
so the other side can check them) and a status group (``--status-every N``: with every Nth
answer only), and sends a status every 50 ms anyway
(``NAV_STALE`` set when the latest sample is older than ``--stale-s``).

``... peer burst --bus ... --groups N`` waits for ``go`` on stdin, then sends N nav groups
back-to-back plus frames the receiver's filter must keep out (other ids, an extended id), and
one undefined id inside the nav range, and prints one JSON line saying what it sent.

Both print ``ready`` once the bus is open and stop on ``stop`` or end of stdin; ``autopilot``
prints one JSON line with its results (answered ticks, link statistics) before exiting.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time

import can

from .faults import unknown_id_frame
from .link import CanVehicleLink
from .protocol import FAULT_NAV_REJECTED, FAULT_NAV_STALE
from .vehicle import CanNavPublisher

FOREIGN_IDS = (0x300, 0x301, 0x0F0, 0x7FF, 0x1FF)
FOREIGN_EXT_ID = 0x18FF0100


def reference_thrusts(tick: int, state) -> list[float]:
    """The deterministic answer of the test autopilot: 5 thrusts [N] from (tick, state)."""
    def c(v: float) -> float:
        return float(max(-30000, min(30000, round(v))))
    return [c(state[0] * 10.0), c(state[5] * 1000.0), c(state[4] * 1000.0), c(tick % 1000), c(-(tick % 997))]


def reference_state(tick: int) -> tuple[float, ...]:
    """A deterministic, in-range state for tick ``tick`` (used by both sides of the tests)."""
    t = tick * 0.01
    return (100.0 + 1.5 * t, -20.0 + 0.25 * t, 30.0 + 0.001 * tick, 0.05 * math.sin(t), 0.3 + 0.01 * t,
            1.5, 0.02 * math.cos(t), -0.01, 0.001 * tick % 0.5, -0.002)


def _stdin_watcher(flag: threading.Event, go: threading.Event) -> None:
    for line in sys.stdin:
        word = line.strip()
        if word == "go":
            go.set()
        elif word == "stop":
            break
    flag.set()
    go.set()


def run_autopilot(bus_cfg: dict, stale_s: float, log_path: str | None, status_every: int = 1,
                  protocol: str = "dbc") -> dict:
    stop, go = threading.Event(), threading.Event()
    link = _link(bus_cfg, log_path, protocol)
    threading.Thread(target=_stdin_watcher, args=(stop, go), daemon=True).start()
    print("ready", flush=True)
    answered: list[int] = []
    last_status = 0.0
    last_tick = None
    last_rejected = 0
    try:
        while not stop.is_set():
            link.poll(time.monotonic(), timeout_s=0.005)
            now = time.monotonic()
            nav = link.latest_nav()
            faults = 0
            age = link.nav_age_s(now)
            if age > stale_s:
                faults |= FAULT_NAV_STALE
            if link.stats.rejected != last_rejected:
                faults |= FAULT_NAV_REJECTED
            if nav is not None and (nav.tick, nav.counter) != last_tick:
                last_tick = (nav.tick, nav.counter)
                link.send_commands(nav.tick, reference_thrusts(nav.tick, nav.state))
                answered.append(nav.tick)
                if status_every and len(answered) % status_every == 0:
                    link.send_status(mode="MISSION", armed=True, faults=faults, nav_age_s=age,
                                     loop_count=len(answered))
                    last_status = now
                    last_rejected = link.stats.rejected
            elif now - last_status > 0.05:
                link.send_status(mode="MISSION", armed=True, faults=faults, nav_age_s=age, loop_count=len(answered))
                last_status = now
                last_rejected = link.stats.rejected
    finally:
        link.close()
    out = {"answered": answered, "stats": link.stats.as_dict()}
    node = getattr(link, "node", None)  # the DroneCAN link: its rejected transfers and ESC feedback
    if node is not None:
        out["dronecan_rejected"] = dict(node.rx.rejected)
        out["escs_heard"] = sorted(node.feedback.escs)
    return out


def _link(bus_cfg: dict, log_path: str | None, protocol: str) -> CanVehicleLink:
    """The DBC link, or (``dronecan``) the DroneCAN actuator link on the default layout at 100 Hz."""
    if protocol == "dbc":
        return CanVehicleLink(bus_cfg, log_path=log_path)
    from autopilot.core.allocation import default_layout

    from .dronecan.link import DroneCanVehicleLink
    from .dronecan.profile import parse_profile

    return DroneCanVehicleLink(bus_cfg, profile=parse_profile(None, default_layout()), rate_hz=100.0,
                               log_path=log_path)


def _send(bus: can.BusABC, msg: can.Message) -> None:
    for _ in range(2000):
        try:
            bus.send(msg, timeout=0.1)
            return
        except can.CanError:
            time.sleep(0.001)  # transmit queue full (ENOBUFS): wait for the bus to drain
    raise RuntimeError("could not send")


def run_burst(bus_cfg: dict, groups: int) -> dict:
    stop, go = threading.Event(), threading.Event()
    pub = CanNavPublisher(bus_cfg)
    threading.Thread(target=_stdin_watcher, args=(stop, go), daemon=True).start()
    print("ready", flush=True)
    go.wait()
    foreign = 0
    try:
        if not stop.is_set():
            for k in range(groups):
                for m in pub.nav_frames(k, k * 0.01, reference_state(k)):
                    _send(pub.bus, m)
                pub.nav_counter = pub.nav_counter + 1
                if k % 10 == 0:
                    fid = FOREIGN_IDS[(k // 10) % len(FOREIGN_IDS)]
                    _send(pub.bus, can.Message(arbitration_id=fid, data=bytes(8), is_extended_id=False))
                    _send(pub.bus, can.Message(arbitration_id=FOREIGN_EXT_ID, data=bytes(8), is_extended_id=True))
                    foreign += 2
            _send(pub.bus, unknown_id_frame(0x10F))
        # report at once (the receiver reads only after the whole burst), then wait for stop
        print(json.dumps({"sent_groups": groups, "foreign": foreign, "unknown_in_range": 1}), flush=True)
        stop.wait(10.0)
    finally:
        pub.close()
    return {}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m autopilot.links.can.peer")
    ap.add_argument("mode", choices=("autopilot", "burst"))
    ap.add_argument("--bus", required=True, help="bus configuration as JSON")
    ap.add_argument("--stale-s", type=float, default=0.2)
    ap.add_argument("--groups", type=int, default=300)
    ap.add_argument("--log", default=None, help="bus log file (.log/.asc/.blf)")
    ap.add_argument("--protocol", choices=("dbc", "dronecan"), default="dbc",
                    help="autopilot: answer with a DBC command group, or a DroneCAN RawCommand")
    ap.add_argument("--status-every", type=int, default=1,
                    help="autopilot: a status group with every Nth answer (0: only every 50 ms)")
    args = ap.parse_args(argv)
    cfg = json.loads(args.bus)
    if args.mode == "autopilot":
        print(json.dumps(run_autopilot(cfg, args.stale_s, args.log, args.status_every, args.protocol)), flush=True)
    else:
        run_burst(cfg, args.groups)
    return 0


if __name__ == "__main__":
    sys.exit(main())
