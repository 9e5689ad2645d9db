"""The vehicle side of the DroneCAN tests: a nav source and a ``dronecan`` ESC/servo node, in one thread.

The daemon runs as its own process; this side talks to it through the loopback hub (or a kernel vcan),
the nav source with the project's DBC publisher, the ESC/servo node with the ``dronecan`` package on
python-can's own socketcand client (or dronecan's native SocketCAN driver): nothing of the
autopilot's DroneCAN code is on this side.
"""

from __future__ import annotations

import threading
import time

from autopilot.core.allocation import default_layout
from autopilot.links.can.dronecan.peer import FakeActuatorNodes
from autopilot.links.can.vehicle import CanNavPublisher

N_FINS = 4


def layout_with_fins() -> dict:
    """The default thrusters and four fins (the actuators config section)."""
    fins = [{"name": f"fin{j}", "position": [-2.5, 0.0, 0.0], "lift_direction": [0.0, 0.0, 1.0] if j < 2
             else [0.0, 1.0, 0.0], "lift_coefficient": 50.0, "max_angle": 0.4} for j in range(N_FINS)]
    return {"thrusters": [t.to_dict() for t in default_layout().thrusters], "fins": fins}


class VehicleSide(threading.Thread):
    """Nav at ``nav_rate_hz`` (state ``state``, always valid) and esc.Status of every ESC at
    ``status_rate_hz``, both on the monotonic clock, while the peer node handles what comes."""

    def __init__(self, nav_bus_config: dict, peer: FakeActuatorNodes, state=(0.0,) * 10, nav_rate_hz=100.0,
                 status_rate_hz=50.0):
        super().__init__(daemon=True)
        self.pub = CanNavPublisher(nav_bus_config)
        self.peer = peer
        self.state = tuple(state)
        self.nav_period, self.status_period = 1.0 / nav_rate_hz, 1.0 / status_rate_hz
        self.stop_event = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            t0 = time.monotonic()
            next_nav = next_status = t0
            k = 0
            while not self.stop_event.is_set():
                now = time.monotonic()
                if now >= next_nav:
                    self.pub.send_nav(k, now - t0, self.state)
                    k += 1
                    next_nav += self.nav_period
                if now >= next_status:
                    self.peer.send_esc_status()
                    self.peer.send_actuator_status()
                    next_status += self.status_period
                self.peer.spin(max(0.0, min(next_nav, next_status) - time.monotonic()))
        except BaseException as exc:  # noqa: BLE001 - reported by the test that reads .error
            self.error = exc

    def stop(self) -> None:
        self.stop_event.set()
        self.join(5)
        self.pub.close()


def wait_until(predicate, timeout_s: float, step_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


def rate_hz(received, window_s: float, settle_s: float = 0.2) -> float:
    """Messages per second of ``received`` (a deque of Received) sent in a ``window_s`` window that ended
    ``settle_s`` ago, by the bus's time stamps: a peer thread that takes frames in late does not bias it."""
    end = time.time() - settle_s
    return sum(1 for r in list(received) if end - window_s < r.t_bus <= end) / window_s
