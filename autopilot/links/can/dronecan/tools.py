"""``auv-can``: bench tools for DroneCAN ESCs and servos, the first time a thruster is wired.

    auv-can nodes [BUS]                         the nodes on the bus: NodeStatus, then GetNodeInfo each
    auv-can spin  [BUS] --esc I --command C --duration S    one ESC at C (-8191..8191) for S seconds
    auv-can watch [BUS] [--duration S]          esc.Status (and actuator.Status) as they arrive

BUS: ``--interface socketcan --channel can0`` (default ``vcan0``), or ``--interface socketcand --host
127.0.0.1 --port P`` for the loopback hub. The tool is node ``--node-id`` (default 126, the range DSDL
keeps for tools). ``spin`` is disarmed-safe: it refuses while another node commands the ESCs
(RawCommand heard, or ArmingStatus armed) or the ESC is not heard at all; it sends the other ESCs 0,
stops after at most ``MAX_SPIN_S``, and always ends with zero commands, ArmingStatus disarmed and
SafetyState on, also on Ctrl-C. Exit codes: 0 done, 1 refused or nothing heard, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Callable

from autopilot.core.params import ConfigError

from . import messages as m
from .codec import Reassembler, TransferId, message_id, service_id, transfer_frames

TOOL_NODE_ID = 126
MAX_SPIN_S = 30.0
LISTEN_S = 1.5  #: how long ``spin`` listens before it starts, and ``nodes`` waits for NodeStatus [s]
COMMAND_PERIOD_S = 0.01
MODES = {0: "OPERATIONAL", 1: "INITIALIZATION", 2: "MAINTENANCE", 3: "SOFTWARE_UPDATE", 7: "OFFLINE"}
HEALTH = {0: "OK", 1: "WARNING", 2: "ERROR", 3: "CRITICAL"}
SIGNATURES = {(m.NODE_STATUS[0], False): m.NODE_STATUS[1], (m.ESC_STATUS[0], False): m.ESC_STATUS[1],
              (m.ACTUATOR_STATUS[0], False): m.ACTUATOR_STATUS[1], (m.GET_NODE_INFO[0], True): m.GET_NODE_INFO[1],
              (m.RAW_COMMAND[0], False): m.RAW_COMMAND[1], (m.ARMING_STATUS[0], False): m.ARMING_STATUS[1]}


class Bench:
    """The tool's node on an open bus: sends transfers, hands received ones to a callback."""

    def __init__(self, bus, node_id: int = TOOL_NODE_ID) -> None:
        self.bus, self.node_id = bus, node_id
        self.rx = Reassembler(SIGNATURES)
        self._tid: dict = {}

    def send(self, kind, payload: bytes, priority: int, destination: int | None = None) -> None:
        import can

        key = (kind[0], destination)
        tid = self._tid.get(key, 0)
        self._tid[key] = (tid + 1) & 31
        can_id = (message_id(priority, kind[0], self.node_id) if destination is None
                  else service_id(priority, kind[0], True, destination, self.node_id))
        for fid, data in transfer_frames(can_id, payload, tid, kind[1]):
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=True), timeout=0.1)

    def listen(self, seconds: float, on_transfer: Callable[[TransferId, bytes], None]) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            msg = self.bus.recv(min(left, 0.05))
            if msg is None or not msg.is_extended_id or msg.is_error_frame:
                continue
            done = self.rx.feed(msg.arbitration_id, bytes(msg.data), time.monotonic())
            if done is not None and done[0].source != self.node_id:
                on_transfer(*done)


def list_nodes(bench: Bench, out=print) -> int:
    """NodeStatus for ``LISTEN_S``, then GetNodeInfo of every node heard; one line per node."""
    status: dict[int, m.NodeStatus] = {}
    infos: dict[int, m.NodeInfo] = {}

    def take(meta: TransferId, payload: bytes) -> None:
        if not meta.service and meta.dtid == m.NODE_STATUS[0]:
            status[meta.source] = m.decode_node_status(payload)
        elif meta.service and not meta.request and meta.dtid == m.GET_NODE_INFO[0] \
                and meta.destination == bench.node_id:
            infos[meta.source] = m.decode_node_info(payload)

    bench.listen(LISTEN_S, take)
    for node in sorted(status):
        bench.send(m.GET_NODE_INFO, b"", 30, destination=node)
        bench.listen(0.3, take)
    if not status:
        out("no DroneCAN node heard (NodeStatus) on the bus")
        return 1
    out(f"{'node':>4}  {'health':<8}{'mode':<16}{'uptime_s':>9}  name / software / unique_id")
    for node in sorted(status):
        s, info = status[node], infos.get(node)
        what = (f"{info.name}  sw {info.software_version[0]}.{info.software_version[1]}  {info.unique_id.hex()}"
                if info else "(no GetNodeInfo answer)")
        out(f"{node:>4}  {HEALTH.get(s.health, s.health):<8}{MODES.get(s.mode, s.mode):<16}{s.uptime_sec:>9}  {what}")
    return 0


def watch(bench: Bench, seconds: float, out=print) -> int:
    """Print esc.Status and actuator.Status for ``seconds``; 1 if none came."""
    seen = [0]

    def take(meta: TransferId, payload: bytes) -> None:
        if meta.service:
            return
        if meta.dtid == m.ESC_STATUS[0]:
            s = m.decode_esc_status(payload)
            out(f"esc {s.esc_index:>2} node {meta.source:>3}  rpm {s.rpm:>7}  {s.voltage_v:6.2f} V"
                f"  {s.current_a:7.2f} A  {s.temperature_k - 273.15:6.1f} C  power {s.power_rating_pct:>3} %"
                f"  errors {s.error_count}")
            seen[0] += 1
        elif meta.dtid == m.ACTUATOR_STATUS[0]:
            s = m.decode_actuator_status(payload)
            out(f"actuator {s.actuator_id:>3} node {meta.source:>3}  position {s.position:8.4f}  force {s.force:8.3f}"
                f"  speed {s.speed:8.3f}  power {s.power_rating_pct:>3} %")
            seen[0] += 1

    bench.listen(seconds, take)
    if not seen[0]:
        out("no esc.Status or actuator.Status heard")
    return 0 if seen[0] else 1


def spin(bench: Bench, esc: int, command: int, seconds: float, out=print) -> int:
    """One ESC at ``command`` for ``seconds`` (see the module docstring for the safety rules)."""
    if not 0 <= esc < m.MAX_ESCS or not -8191 <= command <= 8191 or not 0 < seconds <= MAX_SPIN_S:
        raise ConfigError(f"spin: --esc 0-{m.MAX_ESCS - 1}, --command -8191..8191, --duration 0-{MAX_SPIN_S:g} s")
    seen = {"others": set(), "esc": False}

    def take(meta: TransferId, payload: bytes) -> None:
        if meta.service:
            return
        if meta.dtid == m.RAW_COMMAND[0] and any(m.decode_raw_command(payload)):
            seen["others"].add(f"node {meta.source} sends non-zero RawCommand")
        elif meta.dtid == m.ARMING_STATUS[0] and m.decode_u8(payload) == m.ARMING_FULLY_ARMED:
            seen["others"].add(f"node {meta.source} is armed")
        elif meta.dtid == m.ESC_STATUS[0] and m.decode_esc_status(payload).esc_index == esc:
            seen["esc"] = True

    bench.listen(LISTEN_S, take)
    if seen["others"]:
        out("refused: another node drives the ESCs (" + "; ".join(sorted(seen["others"])) + "); disarm it first")
        return 1
    if not seen["esc"]:
        out(f"refused: ESC {esc} is not heard (no esc.Status): check wiring, node ID and ESC index")
        return 1
    cmd = [0] * (esc + 1)
    cmd[esc] = command
    out(f"ESC {esc} at {command} for {seconds:g} s (Ctrl-C stops)")
    try:
        _drive(bench, cmd, seconds, take)
    except KeyboardInterrupt:
        out("interrupted")
    finally:
        _stop_all(bench, len(cmd))
    out("stopped: zero commands, disarmed, safety on")
    return 0


def _drive(bench: Bench, cmd: list[int], seconds: float, take) -> None:
    end = time.monotonic() + seconds
    next_safety = 0.0
    while (now := time.monotonic()) < end:
        if now >= next_safety:  # what a stock node waits for: armed, safety off (2 Hz)
            bench.send(m.ARMING_STATUS, m.encode_u8(m.ARMING_FULLY_ARMED), 24)
            bench.send(m.SAFETY_STATE, m.encode_u8(m.SAFETY_OFF), 24)
            next_safety = now + 0.5
        bench.send(m.RAW_COMMAND, m.encode_raw_command(cmd), 7)
        bench.listen(COMMAND_PERIOD_S, take)


def _stop_all(bench: Bench, n: int) -> None:
    for _ in range(3):
        bench.send(m.RAW_COMMAND, m.encode_raw_command([0] * n), 7)
    bench.send(m.ARMING_STATUS, m.encode_u8(m.ARMING_DISARMED), 24)
    bench.send(m.SAFETY_STATE, m.encode_u8(m.SAFETY_ON), 24)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="auv-can", description="DroneCAN bench tools: nodes, spin one ESC, watch ESCs")
    bus = argparse.ArgumentParser(add_help=False)
    bus.add_argument("--interface", default="socketcan", help="python-can interface (socketcan, socketcand, ...)")
    bus.add_argument("--channel", default="vcan0")
    bus.add_argument("--host", help="socketcand host (the loopback hub: 127.0.0.1)")
    bus.add_argument("--port", type=int, help="socketcand port")
    bus.add_argument("--bitrate", type=int, help="for interfaces that set it (SocketCAN: ip link)")
    bus.add_argument("--node-id", type=int, default=TOOL_NODE_ID, help="this tool's node ID (default 126)")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("nodes", parents=[bus], help="list the nodes on the bus (NodeStatus, GetNodeInfo)")
    s = sub.add_parser("spin", parents=[bus], help="one ESC at a command for a time, then zero")
    s.add_argument("--esc", type=int, required=True, help="ESC index (RawCommand position, 0-19)")
    s.add_argument("--command", type=int, required=True, help="-8191 (full reverse) .. 8191 (full forward)")
    s.add_argument("--duration", type=float, default=2.0, help=f"seconds, at most {MAX_SPIN_S:g}")
    w = sub.add_parser("watch", parents=[bus], help="print esc.Status / actuator.Status")
    w.add_argument("--duration", type=float, default=10.0, help="seconds")
    return p


def open_tool_bus(args):
    from ..bus import open_bus

    cfg = {"interface": args.interface, "channel": args.channel}
    for key in ("host", "port", "bitrate"):
        if getattr(args, key) is not None:
            cfg[key] = getattr(args, key)
    return open_bus(cfg)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if not 1 <= args.node_id <= 127:
            raise ConfigError(f"--node-id: 1-127, got {args.node_id}")
        bus = open_tool_bus(args)
    except ConfigError as exc:
        print(f"auv-can: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"auv-can: cannot open the bus: {exc}", file=sys.stderr)
        return 1
    bench = Bench(bus, args.node_id)
    try:
        if args.command == "nodes":
            return list_nodes(bench)
        if args.command == "watch":
            return watch(bench, args.duration)
        return spin(bench, args.esc, args.command, args.duration)
    except ConfigError as exc:
        print(f"auv-can: {exc}", file=sys.stderr)
        return 2
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main())
