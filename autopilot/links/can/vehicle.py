"""The vehicle's (or the software-in-the-loop bridge's) side of the bus.

:class:`CanNavPublisher` sends navigation frame groups and receives, validates and decodes the
autopilot's command and status groups. The SIL bridge runs in lock step with it::

    pub = CanNavPublisher(bus_config)
    for k in range(n):
        pub.send_nav(k, t, plant_state)              # tick k, time of validity t [s], 10 states SI
        cmd = pub.receive_commands(k, timeout_s=1.0)  # CommandSample echoing tick k, or None
        if cmd is None: ...autopilot did not answer...
        wrench = achieved_wrench(layout, cmd.thrusts[:n_thr], cmd.fins[:n_fin], u=plant_state[5])
        ...apply wrench (tau_u = X, tau_q = M, tau_r = N) to the plant, step it...
    pub.close()

``receive_commands`` is the one blocking call (bounded by ``timeout_s`` of wall time; the
simulator side may block, the autopilot side never does). ``nav_frames`` / ``send_frames``
give the raw frames, for the fault-injection helpers in :mod:`autopilot.links.can.faults`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import can

from .bus import open_bus
from .buslog import BusLogger
from .link import GroupSender, bus_channel_name, send_messages
from .protocol import (CMD_ENABLE, CMD_FAILSAFE, CMD_SATURATED, MODES, N_FIN_SLOTS, N_THRUST_SLOTS,
                       NAV_ALL_VALID, codec, nav_values)
from .validation import GroupReceiver, RxStats

_MODE_NAMES = {v: k for k, v in MODES.items()}


@dataclass(frozen=True)
class CommandSample:
    """A validated command group: ``thrusts`` [N] (6 slots), ``fins`` [rad] (4 slots)."""

    tick: int
    thrusts: tuple[float, ...]
    fins: tuple[float, ...]
    flags: int
    counter: int = 0

    @property
    def enable(self) -> bool:
        return bool(self.flags & CMD_ENABLE)

    @property
    def saturated(self) -> bool:
        return bool(self.flags & CMD_SATURATED)

    @property
    def failsafe(self) -> bool:
        return bool(self.flags & CMD_FAILSAFE)


@dataclass(frozen=True)
class StatusSample:
    mode: str
    armed: bool
    faults: int
    nav_age_s: float  #: NaN when the autopilot has no valid nav sample
    overruns: int
    loop_count: int
    exec_time_s: float
    exec_time_max_s: float
    rejections: dict = field(default_factory=dict)  #: per reason, saturating at 255 ("255 or more")


def command_from_values(v: Mapping[str, Any]) -> CommandSample:
    return CommandSample(tick=int(v["Tick"]), thrusts=tuple(float(v[f"Thrust{i}"]) for i in range(N_THRUST_SLOTS)),
                         fins=tuple(float(v[f"Fin{i}"]) for i in range(N_FIN_SLOTS)), flags=int(v["CmdFlags"]),
                         counter=int(v["_counter"]))


def status_from_values(v: Mapping[str, Any]) -> StatusSample:
    return StatusSample(
        mode=_MODE_NAMES.get(int(v["Mode"]), str(int(v["Mode"]))), armed=bool(v["Armed"]), faults=int(v["Faults"]),
        nav_age_s=float(v["NavAge"]), overruns=int(v["Overruns"]), loop_count=int(v["LoopCount"]),
        exec_time_s=float(v["ExecTime"]), exec_time_max_s=float(v["ExecTimeMax"]),
        rejections={"length": int(v["RejLength"]), "unknown_id": int(v["RejUnknownId"]),
                    "checksum": int(v["RejChecksum"]), "counter": int(v["RejCounter"]),
                    "value": int(v["RejValue"]), "incomplete": int(v["RejIncomplete"])})


class CanNavPublisher:
    """Navigation publisher + command/status receiver (see module docstring).

    ``CanNavPublisher(bus_config, log_path=None)`` or ``CanNavPublisher(bus=open_bus)``; the bus
    gets receive filters for the CMD and STATUS identifier ranges."""

    def __init__(self, bus_config: Mapping[str, Any] | None = None, *, log_path: str | Path | None = None,
                 bus: can.BusABC | None = None) -> None:
        self._cmd_codec, self._status_codec = codec("cmd"), codec("status")
        if bus is None:
            if bus_config is None:
                raise ValueError("CanNavPublisher needs a bus_config or a bus")
            bus = open_bus(bus_config, can_filters=[self._cmd_codec.can_filter(), self._status_codec.can_filter()])
        self.bus = bus
        self.logger = BusLogger(log_path, channel=bus_channel_name(bus)) if log_path is not None else None
        self._nav_tx = GroupSender(bus, codec("nav"), self.logger)
        self.cmd_stats = RxStats()
        self.status_stats = RxStats()
        self._cmd_rx = GroupReceiver(self._cmd_codec, self.cmd_stats)
        self._status_rx = GroupReceiver(self._status_codec, self.status_stats)
        self._latest_cmd: CommandSample | None = None
        self._latest_status: StatusSample | None = None
        self._recv_frames = getattr(bus, "recv_frames", None)  # the batch path, where the bus has one
        self._closed = False

    # -- nav out ---------------------------------------------------------------------------
    def nav_frames(self, tick: int, time_of_validity_s: float, state: Sequence[float], *,
                   nav_status: int = NAV_ALL_VALID, counter: int | None = None) -> list[can.Message]:
        """The frames of one nav group (next rolling counter unless ``counter``); not sent."""
        return self._nav_tx.frames(nav_values(tick, time_of_validity_s, state, nav_status), counter)

    def send_nav(self, tick: int, time_of_validity_s: float, state: Sequence[float], *,
                 nav_status: int = NAV_ALL_VALID) -> None:
        """Encode and send one nav group (advances the rolling counter)."""
        self._nav_tx.send(nav_values(tick, time_of_validity_s, state, nav_status))

    def send_frames(self, msgs: Sequence[can.Message], *, advance_counter: bool = True) -> None:
        """Send prepared (possibly corrupted) frames as they are."""
        send_messages(self.bus, msgs, self.logger)
        if advance_counter:
            self._nav_tx.counter = (self._nav_tx.counter + 1) & 0xF

    @property
    def nav_counter(self) -> int:
        """The rolling counter the next nav group will carry."""
        return self._nav_tx.counter

    @nav_counter.setter
    def nav_counter(self, value: int) -> None:
        self._nav_tx.counter = int(value) & 0xF

    # -- commands / status in ------------------------------------------------------------------
    def _handle(self, msg: can.Message) -> CommandSample | None:
        if self.logger is not None:
            self.logger.log_rx(msg)
        return self._handle_frame(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_error_frame,
                                  msg.is_remote_frame, msg.is_fd)

    def _handle_frame(self, fid: int, data, ext: bool, err: bool, remote: bool = False,
                      fd: bool = False) -> CommandSample | None:
        if self._cmd_codec.in_group_range(fid):
            v = self._cmd_rx.feed(fid, data, is_extended=ext, is_remote=remote, is_error=err, is_fd=fd)
            if v is not None:
                self._latest_cmd = command_from_values(v)
                return self._latest_cmd
        elif self._status_codec.in_group_range(fid):
            v = self._status_rx.feed(fid, data, is_extended=ext, is_remote=remote, is_error=err, is_fd=fd)
            if v is not None:
                self._latest_status = status_from_values(v)
        return None

    def _receive(self, timeout_s: float) -> tuple[int, list[CommandSample]]:
        """One receive call (waiting up to ``timeout_s``): frames taken, command groups completed."""
        if self._recv_frames is not None:
            frames = self._recv_frames(timeout_s)
            if frames and self.logger is not None:
                self.logger.log_rx_frames(frames)
            cmds = [self._handle_frame(f[0], f[1], f[2], f[3]) for f in frames]
        else:
            msg = self.bus.recv(timeout_s)
            cmds = [] if msg is None else [self._handle(msg)]
        return len(cmds), [c for c in cmds if c is not None]

    def poll(self, max_frames: int = 10000) -> int:
        """Take in what has arrived without blocking; returns valid command groups seen."""
        n = frames = 0
        while frames < max_frames:
            got, cmds = self._receive(0.0)
            if not got:
                break
            frames += got
            n += len(cmds)
        return n

    def receive_commands(self, tick: int, timeout_s: float = 1.0, spin_s: float = 0.0) -> CommandSample | None:
        """Wait up to ``timeout_s`` for a valid command group echoing ``tick``.

        Command groups for other ticks are taken in (``latest_commands``) and skipped.
        ``spin_s > 0`` polls without sleeping for that long before blocking: lower latency in a
        lock-step loop on a machine with a spare CPU, at the cost of that CPU meanwhile (on a
        single CPU it only delays the other side: leave it 0 there)."""
        if self._latest_cmd is not None and self._latest_cmd.tick == tick:
            return self._latest_cmd
        now = time.monotonic()
        deadline = now + timeout_s
        spin_until = now + min(spin_s, timeout_s)
        while True:
            now = time.monotonic()
            remaining = deadline - now
            _, cmds = self._receive(0.0 if now < spin_until else max(remaining, 0.0))
            for cmd in cmds:
                if cmd.tick == tick:
                    return cmd
            if not cmds and remaining <= 0:
                return None

    def latest_commands(self) -> CommandSample | None:
        return self._latest_cmd

    def latest_status(self) -> StatusSample | None:
        return self._latest_status

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.bus.shutdown()
        finally:
            if self.logger is not None:
                self.logger.close()

    def __enter__(self) -> "CanNavPublisher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["CanNavPublisher", "CommandSample", "StatusSample", "command_from_values", "status_from_values"]
