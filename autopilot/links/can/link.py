"""The autopilot's side of the vehicle bus.

:class:`VehicleLink` is the narrow interface the daemon uses; :class:`CanVehicleLink` is its
python-can implementation (any python-can backend: ``socketcan`` on ``can0``/``vcan0`` on a
vehicle, ``socketcand`` against the loopback hub elsewhere). The daemon's loop, per iteration::

    link.poll(now_s)                       # non-blocking: drain, validate, reassemble
    nav = link.latest_nav()                # NavSample or None (last *valid* sample, kept)
    if nav is None or link.nav_age_s(now_s) > timeout: ...failsafe...
    result = allocate(layout, tau, u=nav.state[5])
    link.send_commands(nav.tick, result.thrust, result.fin_angle, saturated=result.saturated)
    link.send_status(mode="MISSION", armed=True, faults=..., nav_age_s=..., ...)

``now_s`` always comes from the caller (wall clock on a vehicle, simulation time in lock-step
SIL): the link reads no clock for anything control-relevant (bus-log timestamps, and the
wall-time bound of the optional ``poll(now_s, timeout_s)`` wait for lock-step use, only).
Rejected frames never replace the last valid sample: :attr:`VehicleLink.stats` counts them per
reason (see :mod:`autopilot.links.can.validation`), and ``nav_age_s`` grows, so staleness is
detected by the caller.

Frames travel one at a time as ``can.Message`` on any python-can bus; on a bus with a batch path
(``send_frames`` / ``recv_frames``: :class:`~autopilot.links.can.socketcand.SocketcandBus`,
:class:`~autopilot.links.can.hub.HubLocalBus`) a group goes out in one write and comes in as
plain tuples, with no ``can.Message`` per frame (the lock-step SIL's speed depends on it). A bus
that fails on receive (the socketcand server gone) is counted in ``stats.bus_errors``.
"""

from __future__ import annotations

import abc
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import can

from .bus import open_bus
from .buslog import BusLogger
from .protocol import (CMD_ENABLE, CMD_FAILSAFE, CMD_SATURATED, MODES, NAV_STATE_SIGNALS, GroupCodec,
                       cmd_values, codec)
from .validation import RxStats, GroupReceiver

#: Frames drained per ``poll`` at most, so a flooded bus cannot stall the control loop.
MAX_FRAMES_PER_POLL = 1000


@dataclass(frozen=True)
class NavSample:
    """A validated navigation sample.

    ``state`` is ``(x, y, z, theta, psi, u, v, w, q, r)`` in SI units
    (:data:`autopilot.core.params.STATE_NAMES`); ``time_of_validity_s`` is on the source's clock;
    ``tick`` is to be echoed in the commands; ``received_at_s`` is the caller's ``now_s`` of the
    ``poll`` that completed the group; ``nav_status`` the NAV_TICK status bits; ``counter``
    the group's rolling counter."""

    state: tuple[float, ...]
    time_of_validity_s: float
    tick: int
    received_at_s: float
    nav_status: int = 0
    counter: int = 0


class VehicleLink(abc.ABC):
    """What the daemon needs from a vehicle bus (see module docstring)."""

    @abc.abstractmethod
    def poll(self, now_s: float, timeout_s: float = 0.0) -> int:
        """Drain and validate what has arrived, without blocking (``timeout_s=0``). Returns the
        number of valid nav groups taken in; ``now_s`` becomes their ``received_at_s``."""

    @abc.abstractmethod
    def latest_nav(self) -> NavSample | None:
        """The latest valid navigation sample, or None before the first one."""

    def nav_age_s(self, now_s: float) -> float:
        """``now_s`` minus the latest sample's reception time; ``inf`` when there is none."""
        nav = self.latest_nav()
        return math.inf if nav is None else now_s - nav.received_at_s

    @abc.abstractmethod
    def send_commands(self, tick: int, thrusts: Sequence[float], fins: Sequence[float] = (), *,
                      enable: bool = True, saturated: bool = False, failsafe: bool = False) -> bool:
        """Send one command group: the echoed ``tick``, thrusts [N] (layout order, at most 6) and
        fin angles [rad] (at most 4). ``enable=False`` sends zeros. Returns False (and counts
        ``stats.tx_errors``) when the bus refused the frames; values the DBC cannot carry raise
        :class:`~autopilot.links.can.protocol.EncodeError`."""

    @abc.abstractmethod
    def send_status(self, *, mode: str | int, armed: bool, faults: int = 0, nav_age_s: float = math.inf,
                    overruns: int = 0, loop_count: int = 0, exec_time_s: float = 0.0,
                    exec_time_max_s: float = 0.0) -> bool:
        """Send one status group (rejection counts are added from :attr:`stats`); ``mode`` is a
        name of :data:`~autopilot.links.can.protocol.MODES` or its number. Returns False on a
        transmit error (counted in ``stats.tx_errors``)."""

    @property
    @abc.abstractmethod
    def stats(self) -> RxStats:
        """Receive counters, per rejection reason."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the bus (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class GroupSender:
    """Sends frame groups of one codec on a bus, with its own rolling counter."""

    def __init__(self, bus: can.BusABC, group: GroupCodec, logger: BusLogger | None = None) -> None:
        self.bus = bus
        self.codec = group
        self.logger = logger
        self.counter = 0
        self.groups_sent = 0

    def frames(self, values: Mapping[str, Any], counter: int | None = None) -> list[can.Message]:
        """The group's frames for ``values`` (next counter unless given). Does not send."""
        c = self.counter if counter is None else counter
        return [can.Message(arbitration_id=fid, data=data, is_extended_id=False)
                for fid, data in self.codec.encode(values, c)]

    def send(self, values: Mapping[str, Any]) -> list[tuple[int, bytes]]:
        """Encode and send one group (the counter advances even if sending fails); returns its
        ``(id, data)`` frames."""
        frames = self.codec.encode(values, self.counter)
        self.counter = (self.counter + 1) & 0xF
        send_group(self.bus, frames, self.logger)
        self.groups_sent += 1
        return frames


def send_group(bus: can.BusABC, frames: Sequence[tuple[int, bytes]], logger: BusLogger | None = None,
               timeout: float = 0.05) -> None:
    """Send ``(id, data)`` frames (standard identifiers) in order: in one write on a bus with a
    batch path (:class:`~autopilot.links.can.socketcand.SocketcandBus`), else frame by frame."""
    batch = getattr(bus, "send_frames", None)
    if batch is not None:
        batch(frames, timeout=timeout)
    else:
        for fid, data in frames:
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False), timeout=timeout)
    if logger is not None:
        logger.log_tx_frames(frames)


def send_messages(bus: can.BusABC, msgs: Sequence[can.Message], logger: BusLogger | None = None,
                  timeout: float = 0.05) -> None:
    """Send prepared frames (possibly malformed, for fault injection) one by one, in order."""
    for m in msgs:
        bus.send(m, timeout=timeout)
    if logger is not None:
        for m in msgs:
            logger.log_tx(m)


def bus_channel_name(bus: can.BusABC) -> str:
    """A log-friendly channel name of ``bus`` (no spaces), e.g. ``vcan0``."""
    name = str(getattr(bus, "channel", None) or "can0")
    return "".join(ch for ch in name if not ch.isspace()) or "can0"


def _mod(value: int, bits: int) -> int:
    """A rolling counter (LoopCount): wraps by design, a reader takes differences modulo 2**bits."""
    return int(value) % (1 << bits)


def _saturate(value: int, bits: int) -> int:
    """A count in a ``bits``-wide field: at most its all-ones value, read as "that many or more"
    (a count that wrapped would report 500 rejections as 244)."""
    return min(max(int(value), 0), (1 << bits) - 1)


def status_values(stats: RxStats, *, mode: str | int, armed: bool, faults: int, nav_age_s: float,
                  overruns: int, loop_count: int, exec_time_s: float, exec_time_max_s: float) -> dict:
    if isinstance(mode, str):
        mode = MODES[mode.upper()]
    age = nav_age_s if math.isfinite(nav_age_s) and nav_age_s >= 0 else math.nan
    return {
        "Mode": int(mode), "Armed": int(bool(armed)), "Faults": int(faults) & 0xFFFF,
        "NavAge": min(age, 65.534) if not math.isnan(age) else math.nan,
        "Overruns": _saturate(overruns, 12), "LoopCount": _mod(loop_count, 20),
        "ExecTime": min(max(exec_time_s, 0.0), 0.065534), "ExecTimeMax": min(max(exec_time_max_s, 0.0), 0.065534),
        "RejLength": _saturate(stats.bad_length, 8), "RejUnknownId": _saturate(stats.unknown_id, 8),
        "RejChecksum": _saturate(stats.bad_checksum, 8),
        "RejCounter": _saturate(stats.repeated_counter + stats.skipped_counter, 8),
        "RejValue": _saturate(stats.out_of_range + stats.non_finite, 8),
        "RejIncomplete": _saturate(stats.incomplete_group, 8),
    }


def nav_sample_from_values(values: Mapping[str, Any], received_at_s: float) -> NavSample:
    return NavSample(state=tuple(float(values[n]) for n in NAV_STATE_SIGNALS),
                     time_of_validity_s=float(values["TimeOfValidity"]), tick=int(values["Tick"]),
                     received_at_s=float(received_at_s), nav_status=int(values["NavStatus"]),
                     counter=int(values["_counter"]))


class CanVehicleLink(VehicleLink):
    """:class:`VehicleLink` over python-can.

    ``CanVehicleLink(bus_config, log_path=None)`` opens the bus from a mapping (see
    :mod:`autopilot.links.can.bus`) with a receive filter for the NAV identifier range;
    ``CanVehicleLink.from_bus(bus)`` wraps an already open bus (closed by ``close``).
    ``log_path`` (``.log``/``.asc``/``.blf``) records every frame received and sent.
    """

    def __init__(self, bus_config: Mapping[str, Any] | None = None, *, log_path: str | Path | None = None,
                 bus: can.BusABC | None = None, max_frames_per_poll: int = MAX_FRAMES_PER_POLL) -> None:
        self._nav_codec = codec("nav")
        if bus is None:
            if bus_config is None:
                raise ValueError("CanVehicleLink needs a bus_config or a bus")
            bus = open_bus(bus_config, can_filters=[self._nav_codec.can_filter()])
        self.bus = bus
        self.logger = BusLogger(log_path, channel=bus_channel_name(bus)) if log_path is not None else None
        self._stats = RxStats()
        self._nav_rx = GroupReceiver(self._nav_codec, self._stats)
        self._cmd_tx = GroupSender(bus, codec("cmd"), self.logger)
        self._status_tx = GroupSender(bus, codec("status"), self.logger)
        self._latest: NavSample | None = None
        self._max = int(max_frames_per_poll)
        self._recv_frames = getattr(bus, "recv_frames", None)  # the batch path, where the bus has one
        self._closed = False

    @classmethod
    def from_bus(cls, bus: can.BusABC, **kwargs) -> "CanVehicleLink":
        return cls(bus=bus, **kwargs)

    # -- receive ---------------------------------------------------------------------------
    def poll(self, now_s: float, timeout_s: float = 0.0) -> int:
        """Drain and validate; returns the number of valid nav groups taken in.

        With the default ``timeout_s=0`` it never blocks. A lock-step daemon that has nothing
        to do until the next sample may pass ``timeout_s > 0``: it then waits (wall time, at
        most ``timeout_s``) until a valid group has arrived, and drains what is queued. A bus
        that fails (the server went away) is counted in ``stats.bus_errors``; the nav sample
        then ages, which the caller sees."""
        try:
            if self._recv_frames is not None:
                return self._poll_batches(now_s, timeout_s)
            return self._poll_messages(now_s, timeout_s)
        except (can.CanError, OSError):
            self._stats.bus_errors += 1
            if timeout_s > 0:
                time.sleep(timeout_s)  # a dead bus fails at once: wait as asked rather than spin
            return 0

    def _take(self, values, now_s: float) -> None:
        self._latest = nav_sample_from_values(values, now_s)

    def _poll_batches(self, now_s: float, timeout_s: float) -> int:
        taken = n = 0
        feed = self._nav_rx.feed
        deadline = time.monotonic() + timeout_s if timeout_s > 0 else None
        while True:
            wait = 0.0 if taken or deadline is None else max(deadline - time.monotonic(), 0.0)
            frames = self._recv_frames(wait, max_frames=self._max - n)
            if not frames:
                if taken or wait <= 0.0:
                    return taken
                continue
            if self.logger is not None:
                self.logger.log_rx_frames(frames)
            for fid, data, ext, err, _ts in frames:
                values = feed(fid, data, is_extended=ext, is_error=err)
                if values is not None:
                    self._take(values, now_s)
                    taken += 1
            n += len(frames)
            if n >= self._max:
                self._stats.overflow_polls += 1
                return taken

    def _poll_messages(self, now_s: float, timeout_s: float) -> int:
        taken = 0
        recv = self.bus.recv
        feed = self._nav_rx.feed
        deadline = time.monotonic() + timeout_s if timeout_s > 0 else None
        for _ in range(self._max):
            wait = 0.0
            if deadline is not None and taken == 0:
                wait = max(deadline - time.monotonic(), 0.0)
            msg = recv(wait)
            if msg is None:
                if deadline is None or taken or wait <= 0.0:
                    break
                continue
            if self.logger is not None:
                self.logger.log_rx(msg)
            values = feed(msg.arbitration_id, msg.data, is_extended=msg.is_extended_id,
                          is_remote=msg.is_remote_frame, is_error=msg.is_error_frame, is_fd=msg.is_fd)
            if values is not None:
                self._take(values, now_s)
                taken += 1
        else:
            self._stats.overflow_polls += 1
        return taken

    def latest_nav(self) -> NavSample | None:
        return self._latest

    @property
    def stats(self) -> RxStats:
        return self._stats

    # -- transmit --------------------------------------------------------------------------
    def send_commands(self, tick: int, thrusts: Sequence[float], fins: Sequence[float] = (), *,
                      enable: bool = True, saturated: bool = False, failsafe: bool = False) -> bool:
        flags = (CMD_ENABLE if enable else 0) | (CMD_SATURATED if saturated else 0) | (CMD_FAILSAFE if failsafe else 0)
        if not enable:
            thrusts, fins = [0.0] * len(thrusts), [0.0] * len(fins)
        return self._send(self._cmd_tx, cmd_values(tick, thrusts, fins, flags))

    def _send(self, sender: GroupSender, values: Mapping[str, Any]) -> bool:
        try:
            sender.send(values)
            return True
        except (can.CanError, OSError):
            self._stats.tx_errors += 1  # the caller sees it in stats (FAULT_CAN_TX)
            return False

    def send_status(self, *, mode: str | int, armed: bool, faults: int = 0, nav_age_s: float = math.inf,
                    overruns: int = 0, loop_count: int = 0, exec_time_s: float = 0.0,
                    exec_time_max_s: float = 0.0) -> bool:
        return self._send(self._status_tx, status_values(
            self._stats, mode=mode, armed=armed, faults=faults, nav_age_s=nav_age_s, overruns=overruns,
            loop_count=loop_count, exec_time_s=exec_time_s, exec_time_max_s=exec_time_max_s))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.bus.shutdown()
        finally:
            if self.logger is not None:
                self.logger.close()
