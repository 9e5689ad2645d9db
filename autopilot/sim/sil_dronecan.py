"""The SIL bridge's actuators over DroneCAN (``auv-sim run --loop daemon --can-protocol dronecan``).

The bridge plays the vehicle's ESCs and fin servos as one stock-like node built with the ``dronecan``
package (:class:`~autopilot.links.can.dronecan.peer.FakeActuatorNodes`), on its own connection to the
bus; the nav frames still go out on the DBC publisher. The node turns what it receives into the
plant's inputs as perfect actuators of the configured profile would: RawCommand counts through the
thrust curve back to newtons, UNITLESS servo commands times the fin travel (the same profile the
daemon scales with, so only the wire's quantisation separates the two: int14 steps of 1/8191 of the
range, float16 fins), and the last ArrayCommand held between its 50 Hz updates. It answers with
esc.Status (``STATUS_RATE_HZ`` of simulation time), so the daemon's actuator failsafe stays quiet.

Lock step: DroneCAN commands carry no tick, so the answer to nav tick ``k`` is the first RawCommand
that arrives after nav ``k`` was sent (the daemon sends one per tick it runs).

``python -m autopilot.sim.sil_dronecan_compare`` flies a mission over both protocols
(:mod:`autopilot.sim.sil_dronecan_compare`).
"""

from __future__ import annotations

import time

import can

from autopilot.links.can.dronecan.profile import DroneCanProfile
from autopilot.links.can.vehicle import CommandSample
from autopilot.links.can.protocol import CMD_ENABLE

STATUS_RATE_HZ = 20.0  #: esc.Status rate of the simulated ESCs (simulation time) [Hz]


class DroneCanActuators:
    """The bridge's ESC/servo node; ``bus``: an open python-can bus (a hub's local bus) or a bus config."""

    def __init__(self, bus, profile: DroneCanProfile, dt: float) -> None:
        from autopilot.links.can.dronecan.peer import FakeActuatorNodes

        if isinstance(bus, dict):
            bus = _open_peer_bus(bus)
        self.profile = profile
        self.nodes = FakeActuatorNodes(bus, profile.n_esc_slots, reversible=_reversible(profile))
        self._status_every = max(1, int(round(1.0 / (STATUS_RATE_HZ * dt))))

    def log_to(self, logger) -> None:
        """Write the node's frames, both ways, into the bridge's bus log (a
        :class:`~autopilot.links.can.buslog.BusLogger`), so the run's log has the DroneCAN side too."""
        def hook(direction, frame):
            if direction == "rx":
                logger.log_rx_frames([(frame.id, bytes(frame.data), frame.extended, False, 0.0)])
            else:
                logger.log_tx_frames([(frame.id, bytes(frame.data))], extended=True)

        self.nodes.driver.add_io_hook(hook)

    def mark(self) -> int:
        """The number of RawCommands so far: call before sending the nav an answer is awaited for."""
        return self.nodes.raw_count

    def wait_answer(self, mark: int, timeout_s: float) -> CommandSample | None:
        """The commands of the first RawCommand after ``mark``, as plant inputs; None on timeout."""
        if not self.nodes.wait_raw(mark, timeout_s):
            return None
        n = self.nodes
        return self._sample(n.raw[len(n.raw) - (n.raw_count - mark)].values)

    def latest(self) -> CommandSample | None:
        """Real time: whatever came last (the node is spun first)."""
        self.nodes.spin(0.0)
        return self._sample(self.nodes.raw[-1].values) if self.nodes.raw else None

    def after_tick(self, tick: int) -> None:
        """Per flight tick: esc.Status at its rate."""
        if tick % self._status_every == 0:
            self.nodes.send_esc_status()

    def _sample(self, raw: tuple) -> CommandSample:
        thrusts = tuple(esc.thrust(raw[esc.esc_index] if esc.esc_index < len(raw) else 0) for esc in self.profile.escs)
        fins = (0.0,) * len(self.profile.servos)
        if self.nodes.arrays:
            by_id = {aid: value for aid, _kind, value in self.nodes.arrays[-1].values}
            fins = tuple(s.angle(by_id.get(s.actuator_id, 0.0)) for s in self.profile.servos)
        armed = bool(self.nodes.arming) and self.nodes.arming[-1].values == 255
        return CommandSample(tick=0, thrusts=thrusts, fins=fins, flags=CMD_ENABLE if armed else 0)

    @property
    def transfer_errors(self) -> int:
        return self.nodes.transfer_errors

    def close(self) -> None:
        self.nodes.close()


def _reversible(profile: DroneCanProfile) -> list[bool]:
    out = [True] * profile.n_esc_slots
    for esc in profile.escs:
        out[esc.esc_index] = esc.reversible
    return out


def _open_peer_bus(config: dict) -> can.BusABC:
    """python-can's own bus for the peer (its socketcand client, not the project's)."""
    if config["interface"] == "socketcand":
        return can.Bus(interface="socketcand", channel=config["channel"], host=config["host"], port=config["port"])
    return can.Bus(interface=config["interface"], channel=config["channel"])


def wait_for_first_answer(actuators: DroneCanActuators, send_nav, daemon, timeout_s: float) -> None:
    """The handshake: nav tick 0 until a RawCommand answers (the daemon is up and on the bus)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if daemon.poll() is not None:
            raise RuntimeError(f"the daemon exited with {daemon.returncode} (see daemon.log)")
        mark = actuators.mark()
        send_nav()
        if actuators.wait_answer(mark, 0.25) is not None:
            return
    raise RuntimeError("the daemon sent no DroneCAN RawCommand")
