"""``auv-bench can``: cost of the CAN protocol and round-trip latency of the link.

Measures

* codec: encode (values -> frames, cantools packing, CRC) + decode (frames -> validated values,
  :class:`~autopilot.links.can.validation.GroupReceiver`) per frame group, median over many
  repetitions;
* round trip: a nav group sent by a :class:`~autopilot.links.can.vehicle.CanNavPublisher` in
  this process, through the bus, into a :class:`~autopilot.links.can.link.CanVehicleLink` in a
  second process (``python -m autopilot.links.can.peer autopilot``, status with every 10th
  answer as a 100 Hz daemon at 10 Hz status would) that answers with a command group, until
  that command group is decoded here (median, p99, max) -- over the loopback
  socketcand hub as a third process, over a hub this process hosts (the bridge on a local bus
  of it, as the SIL runs by default: one socket hop each way instead of two) and, when a
  SocketCAN ``vcan0`` exists, over vcan0.

The bridge side is measured as the lock-step SIL bridge runs it (``receive_commands(...,
spin_s=0.002)``: it polls without sleeping for up to 2 ms, then blocks; not on a single CPU)
and, for comparison, blocking at once; the autopilot side always blocks in ``poll(now_s, timeout_s)``. A 1-byte
socketpair ping-pong between two processes gives the machine's own floor (on a shared VM its
p99 alone can exceed 1 ms).

``main(["--json"])`` prints one JSON object: ``codec_us`` (nav + cmd group, encode + decode:
the wire work of one control tick), ``codec_us_by_group``, ``hub_roundtrip_p50_ms``,
``hub_roundtrip_p99_ms``, ``hub_roundtrip_max_ms`` (spinning bridge),
``hub_blocking_roundtrip_p50_ms``/``_p99_ms``, ``local_hub_roundtrip_p50_ms``/``_p99_ms``/
``_max_ms``/``_lost`` (the hub in this process), ``floor_socketpair_p50_ms``/``_p99_ms``,
``vcan_roundtrip_*`` (or null), the DroneCAN rows (:mod:`autopilot.benchmarks.dronecan`):
``dronecan_tick_us`` (own codec: RawCommand + ArrayCommand at 50 Hz, encode + send per tick),
``dronecan_lib_tick_us`` (the same with the ``dronecan`` package), ``dronecan_hub_roundtrip_p50_ms``/
``_p99_ms``/``_max_ms``/``_lost`` (nav in -> RawCommand out), and ``machine``. Otherwise a table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

from autopilot.benchmarks.machine import percentile
from autopilot.links.can import protocol as P
from autopilot.links.can.hub import CanHub, hub_bus_config, start_hub_process
from autopilot.links.can.peer import reference_state
from autopilot.links.can.validation import GroupReceiver


#: How long the bridge side polls without sleeping before it blocks (lock-step SIL setting);
#: 0 on a single CPU (User-Mode Linux), where spinning only delays the other processes.
SPIN_S = 0.002 if (os.cpu_count() or 1) > 1 else 0.0


def machine_info() -> dict:
    """The shared machine description plus the CAN library versions."""
    import can
    import cantools

    from autopilot.benchmarks.machine import machine_info as shared

    info = dict(shared())
    info.update(python_can=can.__version__, cantools=cantools.__version__)
    return info


def _sample_values(group: str) -> dict:
    if group == "nav":
        return P.nav_values(123456, 1234.5678, reference_state(5))
    if group == "cmd":
        return P.cmd_values(123456, [9876.0, -1500.0, 1500.0, 3000.0, -3000.0], [])
    return {"Mode": 2, "Armed": 1, "Faults": 0, "NavAge": 0.01, "Overruns": 0, "LoopCount": 77, "ExecTime": 0.0004,
            "ExecTimeMax": 0.0009, "RejLength": 0, "RejUnknownId": 0, "RejChecksum": 0, "RejCounter": 0,
            "RejValue": 0, "RejIncomplete": 0}


def bench_codec(reps: int = 2000) -> dict:
    out = {}
    for group in ("nav", "cmd", "status"):
        c = P.codec(group)
        values = _sample_values(group)
        enc, dec = [], []
        rx = GroupReceiver(c)
        for i in range(reps):
            t0 = time.perf_counter()
            frames = c.encode(values, i & 0xF)
            t1 = time.perf_counter()
            got = None
            for fid, data in frames:
                got = rx.feed(fid, data)
            t2 = time.perf_counter()
            assert got is not None
            enc.append(t1 - t0)
            dec.append(t2 - t1)
        e, d = statistics.median(enc) * 1e6, statistics.median(dec) * 1e6
        out[group] = {"frames": len(c.frames), "encode_us": e, "decode_us": d, "total_us": e + d}
    return out


def bench_roundtrip(bus_config: dict, n: int, warmup: int = 50, spin_s: float = 0.0, local_hub=None) -> dict:
    """Round trips with the peer on ``bus_config``; the bridge side on the same bus, or on a
    local bus of ``local_hub`` (a :class:`~autopilot.links.can.hub.CanHub` this process drives)."""
    from autopilot.links.can.vehicle import CanNavPublisher

    import threading

    pub = CanNavPublisher(bus=local_hub.local_bus(bus_config["channel"])) if local_hub is not None else None
    peer = subprocess.Popen([sys.executable, "-m", "autopilot.links.can.peer", "autopilot", "--bus",
                             json.dumps(bus_config), "--stale-s", "10", "--status-every", "10"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        line: list[str] = []
        reader = threading.Thread(target=lambda: line.append(peer.stdout.readline()), daemon=True)
        reader.start()
        while reader.is_alive():  # a hub this process drives must serve the peer's connection meanwhile
            if pub is not None:
                pub.poll()
            reader.join(0.005)
        if not line or line[0].strip() != "ready":
            raise RuntimeError("benchmark peer did not start")
        if pub is None:
            pub = CanNavPublisher(bus_config)
        for _ in range(10):  # past the hub's raw-mode grace period
            pub.poll()
            time.sleep(0.005)
        lat = []
        lost = 0
        try:
            for k in range(n + warmup):
                t0 = time.perf_counter()
                pub.send_nav(k, k * 0.01, reference_state(k))
                cmd = pub.receive_commands(k, timeout_s=1.0, spin_s=spin_s)
                dt = time.perf_counter() - t0
                if cmd is None:
                    lost += 1
                elif k >= warmup:
                    lat.append(dt)
        finally:
            pub.close()
        peer.communicate(timeout=30)
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait()
    lat.sort()
    return {"n": len(lat), "lost": lost, "p50_ms": percentile(lat, 50) * 1e3, "p99_ms": percentile(lat, 99) * 1e3,
            "max_ms": (lat[-1] if lat else float("nan")) * 1e3}


def bench_floor(n: int = 3000) -> dict:
    """This machine's floor: a 1-byte ping-pong between two processes over a socketpair."""
    import socket

    a, b = socket.socketpair()
    pid = os.fork()
    if pid == 0:  # child: echo until EOF
        a.close()
        try:
            while True:
                d = b.recv(64)
                if not d:
                    break
                b.send(d)
        finally:
            os._exit(0)
    b.close()
    lat = []
    try:
        for _ in range(n):
            t0 = time.perf_counter()
            a.send(b"x")
            a.recv(64)
            lat.append(time.perf_counter() - t0)
    finally:
        a.close()
        os.waitpid(pid, 0)
    lat.sort()
    return {"p50_ms": percentile(lat, 50) * 1e3, "p99_ms": percentile(lat, 99) * 1e3}


def _vcan_available() -> bool:
    from autopilot.links.can.bus import socketcan_available

    return socketcan_available("vcan0")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-bench can", description="CAN codec cost and link round-trip latency")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ap.add_argument("-n", "--iterations", type=int, default=2000, help="round trips per bus (default 2000)")
    ap.add_argument("--codec-reps", type=int, default=2000)
    ap.add_argument("--no-vcan", action="store_true", help="skip vcan0 even if it exists")
    args = ap.parse_args(argv if argv is not None else sys.argv[1:])

    import importlib.util

    if importlib.util.find_spec("dronecan") is None:  # the peer of the DroneCAN rows
        print("auv-bench can: the DroneCAN rows need the dronecan package: pip install 'auv-autopilot[dronecan]'",
              file=sys.stderr)
        return 2

    info = machine_info()
    codec = bench_codec(args.codec_reps)
    floor = bench_floor()
    with start_hub_process("127.0.0.1", 0) as hub:
        hub_block = bench_roundtrip(hub.bus_config("vcan0"), args.iterations)
        hub_rt = bench_roundtrip(hub.bus_config("vcan0"), args.iterations, spin_s=SPIN_S) if SPIN_S else hub_block
    local = CanHub("127.0.0.1", 0)
    try:
        local_rt = bench_roundtrip(hub_bus_config(local.port), args.iterations, spin_s=SPIN_S, local_hub=local)
    finally:
        local.stop()
    from autopilot.benchmarks import dronecan as dc

    dc_tick = dc.bench_tick(args.codec_reps)
    with start_hub_process("127.0.0.1", 0) as hub:
        dc_rt = dc.bench_roundtrip(hub.bus_config("vcan0"), args.iterations)
    vcan_rt = None
    if not args.no_vcan and _vcan_available():
        vcan_rt = bench_roundtrip({"interface": "socketcan", "channel": "vcan0"}, args.iterations, spin_s=SPIN_S)

    result = {
        "codec_us": codec["nav"]["total_us"] + codec["cmd"]["total_us"],
        "codec_us_by_group": codec,
        "hub_roundtrip_p50_ms": hub_rt["p50_ms"], "hub_roundtrip_p99_ms": hub_rt["p99_ms"],
        "hub_roundtrip_max_ms": hub_rt["max_ms"], "hub_roundtrip_n": hub_rt["n"], "hub_roundtrip_lost": hub_rt["lost"],
        "hub_blocking_roundtrip_p50_ms": hub_block["p50_ms"], "hub_blocking_roundtrip_p99_ms": hub_block["p99_ms"],
        "local_hub_roundtrip_p50_ms": local_rt["p50_ms"], "local_hub_roundtrip_p99_ms": local_rt["p99_ms"],
        "local_hub_roundtrip_max_ms": local_rt["max_ms"], "local_hub_roundtrip_lost": local_rt["lost"],
        "floor_socketpair_p50_ms": floor["p50_ms"], "floor_socketpair_p99_ms": floor["p99_ms"],
        "vcan_roundtrip_p50_ms": vcan_rt["p50_ms"] if vcan_rt else None,
        "vcan_roundtrip_p99_ms": vcan_rt["p99_ms"] if vcan_rt else None,
        "vcan_roundtrip_max_ms": vcan_rt["max_ms"] if vcan_rt else None,
        "dronecan_tick_us": dc_tick["own_us"], "dronecan_lib_tick_us": dc_tick["dronecan_us"],
        "dronecan_tick_p99_us": dc_tick["own_p99_us"], "dronecan_lib_tick_p99_us": dc_tick["dronecan_p99_us"],
        "dronecan_hub_roundtrip_p50_ms": dc_rt["p50_ms"], "dronecan_hub_roundtrip_p99_ms": dc_rt["p99_ms"],
        "dronecan_hub_roundtrip_max_ms": dc_rt["max_ms"], "dronecan_hub_roundtrip_lost": dc_rt["lost"],
        "machine": info,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    from autopilot.benchmarks.machine import machine_line

    print(f"CAN link benchmark -- {machine_line()}, python-can {info['python_can']}, cantools {info['cantools']}")
    print(f"\ncodec: encode + decode per frame group (median of {args.codec_reps})")
    print(f"  {'group':<8}{'frames':>7}{'encode_us':>12}{'decode_us':>12}{'total_us':>11}")
    for g, r in codec.items():
        print(f"  {g:<8}{r['frames']:>7}{r['encode_us']:>12.1f}{r['decode_us']:>12.1f}{r['total_us']:>11.1f}")
    print(f"  one control tick (nav + cmd): {result['codec_us']:.1f} us")
    print(f"\nDroneCAN: RawCommand x{dc.N_ESCS} every tick + ArrayCommand x{dc.N_FINS} every 2nd, encode + send "
          f"(median / p99 of {args.codec_reps})")
    print(f"  own codec        {dc_tick['own_us']:8.1f} us  {dc_tick['own_p99_us']:8.1f} us")
    print(f"  dronecan package {dc_tick['dronecan_us']:8.1f} us  {dc_tick['dronecan_p99_us']:8.1f} us")
    print("\nround trip: nav group in -> command group out (bridge here, autopilot link in a 2nd process)")
    print(f"  {'bus':<38}{'n':>6}{'p50_ms':>9}{'p99_ms':>9}{'max_ms':>9}{'lost':>6}")
    mode = f"bridge spins <= {SPIN_S * 1e3:g} ms" if SPIN_S else "bridge blocks"
    rows = [(f"hub, {mode}", hub_rt)] + ([("hub, bridge blocks", hub_block)] if SPIN_S else [])
    rows.append((f"hub in the bridge, {mode.removeprefix('bridge ')}", local_rt))
    if vcan_rt:
        rows.append((f"vcan0, {mode}", vcan_rt))
    for name, r in rows:
        print(f"  {name:<38}{r['n']:>6}{r['p50_ms']:>9.3f}{r['p99_ms']:>9.3f}{r['max_ms']:>9.3f}{r['lost']:>6}")
    print(f"  {'DroneCAN: nav in -> RawCommand, hub':<38}{dc_rt['n']:>6}{dc_rt['p50_ms']:>9.3f}{dc_rt['p99_ms']:>9.3f}"
          f"{dc_rt['max_ms']:>9.3f}{dc_rt['lost']:>6}")
    print(f"  {'floor: socketpair ping-pong':<38}{'':>6}{floor['p50_ms']:>9.3f}{floor['p99_ms']:>9.3f}")
    if vcan_rt is None:
        print("  vcan0: not available here (run with tools/kernel_can_run.py)")
    target = "met" if hub_rt["p99_ms"] < 1.0 else "NOT met"
    print(f"\ntarget p99 < 1 ms on the hub: {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
