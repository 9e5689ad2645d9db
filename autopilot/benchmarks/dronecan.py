"""The DroneCAN rows of ``auv-bench can``: the wire work of one control tick, and nav-in to command-out.

* tick cost: what the daemon does per control tick with ``can.actuator_protocol: dronecan`` --
  encode and send a RawCommand of 5 ESCs, and every second tick an ArrayCommand of 4 fins (50 Hz at
  100 Hz) -- with the autopilot's own codec (:class:`~autopilot.links.can.dronecan.node.AutopilotNode`,
  frames handed to the bus in one batch) and with the ``dronecan`` package (``Node.broadcast`` through
  :class:`~autopilot.links.can.dronecan.peer.BusDriver`, frame by frame, as the package sends), both
  onto a hub hosted in this process with one listener (median over ``reps`` ticks);
* round trip: a nav group sent here, into the DroneCAN link of a second process
  (``python -m autopilot.links.can.peer autopilot --protocol dronecan``), answered with a RawCommand,
  decoded here by a ``dronecan`` node -- over the loopback hub as a third process.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import threading
import time

from autopilot.benchmarks.machine import percentile

N_ESCS, N_FINS = 5, 4
THRUSTS = (9876.0, -1500.0, 1500.0, 3000.0, -3000.0)
FINS = (0.1, -0.2, 0.05, 0.3)


def _fins_layout():
    from autopilot.core.allocation import ActuatorLayout, default_layout

    fins = [{"name": f"fin{j}", "position": [-2.5, 0.0, 0.0], "lift_direction": [0.0, 0.0, 1.0],
             "lift_coefficient": 50.0, "max_angle": 0.4} for j in range(N_FINS)]
    return ActuatorLayout.from_dict({"thrusters": [t.to_dict() for t in default_layout().thrusters], "fins": fins},
                                    "actuators")


def bench_tick(reps: int = 2000) -> dict:
    """Median encode + send per control tick [us]: own codec and the dronecan package."""
    import dronecan

    from autopilot.links.can.dronecan.node import AutopilotNode
    from autopilot.links.can.dronecan.peer import BusDriver
    from autopilot.links.can.dronecan.profile import parse_profile
    from autopilot.links.can.hub import CanHub

    hub = CanHub("127.0.0.1", 0)
    sink = hub.local_bus("vcan0")  # a listener, so the hub delivers every frame
    own_bus, lib_bus = hub.local_bus("vcan0"), hub.local_bus("vcan0")
    try:
        node = AutopilotNode(parse_profile(None, _fins_layout()), 100.0)
        lib = dronecan.node.Node(BusDriver(lib_bus), node_id=10)
        raw = node.profile.raw_command(THRUSTS)
        arr = node.profile.array_command(FINS)
        E = dronecan.uavcan.equipment
        own, theirs = [], []
        for k in range(reps):
            t0 = time.perf_counter()
            frames = node.raw_command_frames(THRUSTS)
            if k % 2 == 0:
                frames += node.array_command_frames(FINS)
            own_bus.send_frames(frames, extended=True)
            t1 = time.perf_counter()
            lib.broadcast(E.esc.RawCommand(cmd=raw), priority=7)
            if k % 2 == 0:
                lib.broadcast(E.actuator.ArrayCommand(commands=[
                    E.actuator.Command(actuator_id=a, command_type=t, command_value=v) for a, t, v in arr]), priority=8)
            t2 = time.perf_counter()
            own.append(t1 - t0)
            theirs.append(t2 - t1)
            if k % 100 == 0:
                sink.recv_frames(0.0, max_frames=100000)  # keep the listener's queue short
        return {"own_us": statistics.median(own) * 1e6, "dronecan_us": statistics.median(theirs) * 1e6,
                "own_p99_us": percentile(sorted(own), 99) * 1e6,
                "dronecan_p99_us": percentile(sorted(theirs), 99) * 1e6, "reps": reps}
    finally:
        for bus in (sink, own_bus, lib_bus):
            bus.shutdown()
        hub.stop()


def bench_roundtrip(bus_config: dict, n: int, warmup: int = 50) -> dict:
    """Nav group in -> RawCommand out, through the DroneCAN link in a second process (see the docstring)."""
    import can

    from autopilot.links.can.dronecan.peer import FakeActuatorNodes
    from autopilot.links.can.peer import reference_state
    from autopilot.links.can.vehicle import CanNavPublisher

    peer = subprocess.Popen([sys.executable, "-m", "autopilot.links.can.peer", "autopilot", "--protocol", "dronecan",
                             "--bus", json.dumps(bus_config), "--stale-s", "10", "--status-every", "10"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    nodes = None
    try:
        line: list[str] = []
        reader = threading.Thread(target=lambda: line.append(peer.stdout.readline()), daemon=True)
        reader.start()
        reader.join(30)
        if not line or line[0].strip() != "ready":
            raise RuntimeError("benchmark peer did not start")
        pub = CanNavPublisher(bus_config)
        nodes = FakeActuatorNodes(can.Bus(interface="socketcand", channel=bus_config["channel"],
                                          host=bus_config["host"], port=bus_config["port"]), N_ESCS)
        time.sleep(0.1)
        lat, lost = [], 0
        try:
            for k in range(n + warmup):
                mark = nodes.raw_count
                t0 = time.perf_counter()
                pub.send_nav(k, k * 0.01, reference_state(k))
                ok = nodes.wait_raw(mark, 1.0)
                dt = time.perf_counter() - t0
                if not ok:
                    lost += 1
                elif k >= warmup:
                    lat.append(dt)
        finally:
            pub.close()
        peer.communicate("stop\n", timeout=30)
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait()
        if nodes is not None:
            nodes.close()
    lat.sort()
    return {"n": len(lat), "lost": lost, "p50_ms": percentile(lat, 50) * 1e3, "p99_ms": percentile(lat, 99) * 1e3,
            "max_ms": (lat[-1] if lat else float("nan")) * 1e3}
