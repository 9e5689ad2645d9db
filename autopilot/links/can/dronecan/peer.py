"""Stock-like DroneCAN ESC and servo nodes built with the ``dronecan`` package: the autopilot's independent peer.

Used by the DroneCAN software-in-the-loop bridge, the ``auv-can`` bench tools' tests and the tests: none
of the autopilot's codec is used here, so a fault in it shows as a disagreement with ``dronecan``.

:class:`BusDriver` runs a ``dronecan`` node on a python-can bus the caller opened (the loopback hub's
socketcand client, a :class:`~autopilot.links.can.hub.HubLocalBus`, python-can's ``virtual`` bus).
``dronecan`` 1.0.27's own python-can driver cannot be used with python-can >= 4.4 (it calls
``flush_tx_buffer``, which raises there, and passes receive timeouts in milliseconds where python-can
wants seconds); this driver is the package's driver interface implemented afresh, not a copy of it:
timeouts in seconds, no ``flush_tx_buffer``, and each frame's real extended flag, so the node ignores
the 11-bit DBC frames of the same bus.

:class:`FakeActuatorNodes` models an AP_Periph-style node: it records every RawCommand, ArrayCommand,
ArmingStatus and SafetyState with its arrival time, clamps negative commands of one-way ESCs to 0
(as AP_Periph does) and answers with esc.Status per ESC index (:meth:`FakeActuatorNodes.send_esc_status`).
"""

from __future__ import annotations

import collections
import time
from dataclasses import dataclass

import can

try:
    import dronecan
    from dronecan.driver.common import AbstractDriver, CANFrame
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError("the DroneCAN peer nodes need the dronecan package: pip install 'auv-autopilot[dronecan]'") \
        from exc

ESC_NODE_ID = 20


class BusDriver(AbstractDriver):
    """A ``dronecan`` driver on an open python-can bus (see the module docstring)."""

    def __init__(self, bus: can.BusABC) -> None:
        super().__init__()
        self.bus = bus
        self._ahead: collections.deque[CANFrame] = collections.deque()

    def send_frame(self, frame: CANFrame) -> None:
        self.bus.send(can.Message(arbitration_id=frame.id, data=bytes(frame.data), is_extended_id=frame.extended),
                      timeout=0.05)
        frame.ts_monotonic, frame.ts_real = time.monotonic(), time.time()
        self._tx_hook(frame)

    def wait(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` [s] for a frame, keep it for :meth:`receive`; True if one came."""
        if self._ahead:
            return True
        frame = self._recv(timeout_s)
        if frame is None:
            return False
        self._ahead.append(frame)
        return True

    def _recv(self, timeout_s: float | None) -> CANFrame | None:
        msg = self.bus.recv(timeout_s)
        if msg is None or msg.is_error_frame:
            return None
        # the bus's own time stamp where it has one (the hub's: when the sender's frame reached it), so
        # a test can order frames by when they were sent even if this thread takes them in late
        return CANFrame(msg.arbitration_id, bytearray(msg.data), msg.is_extended_id, ts_monotonic=time.monotonic(),
                        ts_real=msg.timestamp or time.time())

    def receive(self, timeout=None):
        frame = self._ahead.popleft() if self._ahead else self._recv(timeout)
        if frame is not None:
            self._rx_hook(frame)
        return frame

    def close(self) -> None:
        self.bus.shutdown()


@dataclass(frozen=True)
class Received:
    """A command as the peer decoded it: when it was handled (monotonic), values, source node, priority,
    and the bus's wall-clock stamp of its first frame (``time.time()`` scale)."""

    t: float
    values: tuple
    source: int
    priority: int
    t_bus: float = 0.0


class FakeActuatorNodes:
    """An ESC + servo node (node ID ``node_id``) on ``bus``: a python-can bus, or a ``dronecan`` driver
    (e.g. the package's native ``dronecan.driver.socketcan.SocketCAN``); see the module docstring."""

    def __init__(self, bus, n_escs: int, node_id: int = ESC_NODE_ID, reversible=None,
                 name: str = "org.auv.fake_esc") -> None:
        self.driver = bus if isinstance(bus, AbstractDriver) else BusDriver(bus)
        info = dronecan.uavcan.protocol.GetNodeInfo.Response()
        info.name = name
        info.software_version.major = 1
        info.hardware_version.unique_id = bytes(range(node_id, node_id + 16))
        self.node = dronecan.node.Node(self.driver, node_id=node_id, mode=0, node_info=info)
        self.n_escs = n_escs
        self.reversible = list(reversible) if reversible is not None else [True] * n_escs
        self.raw = collections.deque(maxlen=100000)  #: Received RawCommands (cmd after the one-way clamp)
        self.raw_count = 0  #: RawCommands received in all (the deque keeps the last 100000)
        self.arrays = collections.deque(maxlen=100000)  #: Received ArrayCommands: ((id, type, value), ...)
        self.arming = collections.deque(maxlen=10000)
        self.safety = collections.deque(maxlen=10000)
        self.node_status: dict[int, collections.deque] = collections.defaultdict(
            lambda: collections.deque(maxlen=1000))  #: NodeStatus by source: Received((uptime, health, mode))
        self.transfer_errors = 0  #: transfers ``dronecan`` refused (bad CRC, toggle, ...)
        self.error_count = [0] * n_escs
        self.silent: set[int] = set()  #: ESC indices that send no esc.Status
        self.node.add_handler(dronecan.uavcan.equipment.esc.RawCommand, self._on_raw)
        self.node.add_handler(dronecan.uavcan.equipment.actuator.ArrayCommand, self._on_array)
        self.node.add_handler(dronecan.uavcan.equipment.safety.ArmingStatus,
                              lambda e: self.arming.append(self._received(e, e.message.status)))
        self.node.add_handler(dronecan.ardupilot.indication.SafetyState,
                              lambda e: self.safety.append(self._received(e, e.message.status)))
        self.node.add_handler(dronecan.uavcan.protocol.NodeStatus, self._on_node_status)

    @staticmethod
    def _received(event, values) -> Received:
        t = event.transfer
        return Received(time.monotonic(), values, t.source_node_id, t.transfer_priority, t.ts_real or 0.0)

    def _on_node_status(self, event) -> None:
        s = event.message
        self.node_status[event.transfer.source_node_id].append(
            self._received(event, (int(s.uptime_sec), int(s.health), int(s.mode))))

    def request_node_info(self, node_id: int, timeout_s: float = 2.0):
        """GetNodeInfo of ``node_id``: the response (name, unique_id, ...), or None."""
        got = []
        self.node.request(dronecan.uavcan.protocol.GetNodeInfo.Request(), node_id,
                          lambda e: got.append(e.response if e is not None else None), timeout=timeout_s)
        deadline = time.monotonic() + timeout_s + 0.5
        while not got and time.monotonic() < deadline:
            self.spin(0.05)
        return got[0] if got else None

    def _on_raw(self, event) -> None:
        cmd = [int(v) for v in event.message.cmd]
        cmd = [0 if v < 0 and i < len(self.reversible) and not self.reversible[i] else v for i, v in enumerate(cmd)]
        self.raw.append(self._received(event, tuple(cmd)))
        self.raw_count += 1

    def _on_array(self, event) -> None:
        self.arrays.append(self._received(event, tuple((c.actuator_id, c.command_type, float(c.command_value))
                                                       for c in event.message.commands)))

    def spin(self, timeout_s: float = 0.0) -> None:
        """Handle what has arrived, waiting up to ``timeout_s`` [s] for the first frame."""
        if timeout_s > 0:
            wait = getattr(self.driver, "wait", None)
            if wait is not None:
                wait(timeout_s)
            else:  # another dronecan driver: let the node wait (it returns after timeout_s)
                self._spin_for(timeout_s)
                return
        try:
            self.node.spin(0)
        except dronecan.transport.TransferError:
            self.transfer_errors += 1

    def _spin_for(self, timeout_s: float) -> None:
        try:
            self.node.spin(timeout_s)
        except dronecan.transport.TransferError:
            self.transfer_errors += 1

    def wait_raw(self, count: int, timeout_s: float) -> bool:
        """Spin until more than ``count`` RawCommands (:attr:`raw_count`) have arrived, or ``timeout_s`` [s]."""
        deadline = time.monotonic() + timeout_s
        while self.raw_count <= count:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.spin(min(left, 0.05))
        return True

    def send_esc_status(self, rpm_per_count: float = 0.5, voltage_v: float = 48.0) -> None:
        """One esc.Status per ESC index not in :attr:`silent`: rpm follows the last command."""
        last = self.raw[-1].values if self.raw else ()
        for i in range(self.n_escs):
            if i in self.silent:
                continue
            cmd = last[i] if i < len(last) else 0
            msg = dronecan.uavcan.equipment.esc.Status(
                error_count=self.error_count[i], voltage=voltage_v, current=abs(cmd) * 1e-3, temperature=300.0,
                rpm=int(cmd * rpm_per_count), power_rating_pct=min(127, abs(cmd) * 100 // 8191), esc_index=i)
            self.node.broadcast(msg, priority=20)

    def send_actuator_status(self, rad_per_unit: float = 0.4) -> None:
        """actuator.Status per actuator of the last ArrayCommand: position = command x ``rad_per_unit``
        (AP_Periph's simulated servos report theirs the same way, at 45 degrees a unit)."""
        if not self.arrays:
            return
        for aid, _kind, value in self.arrays[-1].values:
            self.node.broadcast(dronecan.uavcan.equipment.actuator.Status(
                actuator_id=aid, position=value * rad_per_unit, force=float("nan"), speed=float("nan"),
                power_rating_pct=127), priority=24)

    def close(self) -> None:
        self.node.close()
