#!/usr/bin/env python3
"""What a route's vcan0 delivers between two processes: frames per second and round trip.

    python tools/kernel_can_run.py [--route R] -- .venv/bin/python tools/kernel_can/bus_figures.py

Prints one JSON line: ``frames_per_s`` (a second process sends N frames as fast as the bus takes
them; this one counts what arrives), ``lost``, and the round-trip median / p99 in milliseconds
(this process sends, an echo process answers, ``rt_n`` times). The route's boot time is printed by
the runner itself.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time

import can

N_FRAMES = 5000
RT_N = 300
RCVBUF = 4 * 1024 * 1024


def _bus() -> can.BusABC:
    bus = can.Bus(interface="socketcan", channel="vcan0", receive_own_messages=False)
    import socket

    bus.socket.setsockopt(socket.SOL_SOCKET, 33, RCVBUF)   # SO_RCVBUFFORCE: no drops in bursts
    return bus


def _child(role: str) -> None:
    bus = _bus()
    try:
        if role == "send":
            time.sleep(0.5)
            for i in range(N_FRAMES):
                while True:
                    try:
                        bus.send(can.Message(arbitration_id=0x100, data=i.to_bytes(4, "little"), is_extended_id=False))
                        break
                    except can.CanOperationError:   # transmit queue full: the bus sets the pace
                        time.sleep(0.0005)
        else:   # echo
            for _ in range(RT_N + 10):
                msg = bus.recv(5.0)
                if msg is None:
                    break
                bus.send(can.Message(arbitration_id=0x201, data=msg.data, is_extended_id=False))
    finally:
        bus.shutdown()
        os._exit(0)


def _fork(role: str) -> int:
    pid = os.fork()
    if pid == 0:
        _child(role)
    return pid


def throughput() -> tuple[float, int]:
    bus = _bus()
    pid = _fork("send")
    got, t_first, t_last = 0, None, None
    while got < N_FRAMES:
        msg = bus.recv(2.0)
        if msg is None:
            break
        if msg.arbitration_id == 0x100:
            got += 1
            t_last = time.perf_counter()
            t_first = t_first or t_last
    os.waitpid(pid, 0)
    bus.shutdown()
    rate = (got - 1) / (t_last - t_first) if got > 1 else 0.0
    return rate, N_FRAMES - got


def round_trip() -> list[float]:
    bus = _bus()
    pid = _fork("echo")
    time.sleep(0.5)
    times = []
    for i in range(RT_N):
        t0 = time.perf_counter()
        bus.send(can.Message(arbitration_id=0x200, data=i.to_bytes(4, "little"), is_extended_id=False))
        while True:
            msg = bus.recv(2.0)
            if msg is None or msg.arbitration_id == 0x201:
                break
        if msg is None:
            break
        times.append((time.perf_counter() - t0) * 1e3)
    bus.shutdown()
    os.kill(pid, 9)
    os.waitpid(pid, 0)
    return times


if __name__ == "__main__":
    rate, lost = throughput()
    rt = sorted(round_trip())
    print(json.dumps({"frames_per_s": round(rate), "lost": lost, "rt_n": len(rt),
                      "rt_median_ms": round(statistics.median(rt), 3) if rt else None,
                      "rt_p99_ms": round(rt[int(0.99 * (len(rt) - 1))], 3) if rt else None}))
    sys.exit(0 if rt and lost == 0 else 1)
