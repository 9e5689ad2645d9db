"""The daemon's live MCAP log: the tick hands over a tuple, a background thread writes the file.

The control tick only builds a tuple of plain values (:data:`SAMPLE_FIELDS`) and appends it to a
bounded queue (:meth:`LiveMcap.put`): no JSON, no file, no lock, never a wait. When the queue is
full the sample is dropped and counted (:attr:`LiveMcap.dropped`), so a slow disk can cost log
lines but never a deadline. A writer thread wakes every :data:`DRAIN_PERIOD_S`, turns the samples
into JSON messages on the topics below and writes them through :class:`mcap.writer.Writer`
(chunked, zstd). :meth:`LiveMcap.close` (the daemon's SIGTERM / SIGINT path) drains the queue and
writes the summary, so the file is complete and indexed.

After a crash (``kill -9``, power loss) the file has no summary or footer: the indexed reader
(``make_reader`` on a seekable file) refuses it, but the streaming reader
(:func:`read_unfinished`, ``mcap.stream_reader.StreamReader``) reads every message of the chunks
written before the crash; the open chunk (at most :data:`CHUNK_SIZE_BYTES` of messages, about two
seconds at 100 Hz) is lost. ``mcap recover FILE`` (the Go CLI) rewrites such a file with an index.

Topics (the names :mod:`autopilot.logs.export` gives the same content):

======================  ===========================================================================
``/daemon/nav``         the nav state the daemon used (x, y, z m, theta, psi rad, u, v, w m/s,
                        q, r rad/s); ticks that had a nav sample
``/daemon/reference``   the reference (``x_d`` ... ``r_d``, same units); ticks with a reference
``/daemon/wrench``      demanded ``tau_u`` N, ``tau_q``, ``tau_r`` N m; every tick
``/daemon/actuators``   commanded thrusts ``thrust_<i>`` N and fin angles ``fin_<i>`` rad; every tick
``/daemon/estimates``   ``estimate_ratio_min`` / ``_max`` (adapted / nominal); ticks with a controller
``/daemon/mode``        mode, armed, failsafe, faults; the first tick and every change
``/daemon/loop``        the previous tick's ``exec_s``, ``jitter_s`` and MCAP hand-over
                        ``mcap_enqueue_s`` [s], ``overruns``, ``dropped`` (samples lost so far); every tick
``/daemon/esc``          DroneCAN ESC feedback per thruster ``i``: ``rpm_<i>``, ``voltage_<i>`` V,
                        ``current_<i>`` A, ``temperature_<i>`` K, ``errors_<i>``, ``online_<i>``; at the
                        telemetry rate, only with ``can.actuator_protocol: dronecan``
``/daemon/servos``      DroneCAN servo feedback per fin ``j``: ``servo_position_<j>`` rad,
                        ``servo_force_<j>``, ``servo_speed_<j>``, ``servo_online_<j>``; the same, with fins
``/events``             the pilot's transitions (level, logger, text)
======================  ===========================================================================

Every message carries ``t`` (the daemon's time [s]: the monotonic clock, or ``tick * period`` in
lock step, as in ``flight_log.csv``) and ``tick`` (the nav tick). Log times are
``clock_offset_ns + t`` in nanoseconds, so a viewer shows wall-clock dates.
"""

from __future__ import annotations

import collections
import json
import logging
import threading
from pathlib import Path
from typing import Any, Iterator

import orjson
from mcap.writer import CompressionType, Writer

from autopilot.logs.mcap_file import Channel

log = logging.getLogger("autopilot")

STATE = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
UNITS = "m, rad, m/s, rad/s (NED position, pitch, yaw; body surge, sway, heave velocities; pitch, yaw rates)"

#: The tuple :meth:`LiveMcap.put` takes, in this order. ``nav``, ``reference``, ``estimates`` may be
#: None; ``estimates`` is ``(nominal VehicleParams, surge, pitch, yaw estimate lists)``, which the
#: controller replaces every step and never changes in place; ``events`` a sequence of strings.
SAMPLE_FIELDS = ("t", "tick", "mode", "armed", "failsafe", "faults", "nav", "reference", "tau", "thrusts",
                 "fins", "estimates", "events", "exec_s", "jitter_s", "enqueue_s", "overruns")
#: an optional last field: the DroneCAN feedback (autopilot.links.can.dronecan.node.ActuatorTelemetry) or None
ESC_FIELDS = ("rpm", "voltage", "current", "temperature", "errors", "online")
SERVO_FIELDS = ("servo_position", "servo_force", "servo_speed", "servo_online")

QUEUE_CAPACITY = 20000      #: samples held before the tick drops (about 3 min at 100 Hz)
DRAIN_PERIOD_S = 0.05       #: how often the writer thread empties the queue [s]
CHUNK_SIZE_BYTES = 256 * 1024  #: uncompressed chunk size: what a crash can lose


def run_log_path(setting: str | None, state_dir: Path, stem: str, suffix: str) -> Path | None:
    """A daemon log's path from its setting: ``auto`` names one file per start,
    ``<state_dir>/logs/<stem>-<UTC>.<suffix>`` (the clock gives a name, nothing of control), a string
    is the path, None no log. The bus log (``can.log``) and the MCAP log (``logging.mcap``) alike."""
    if setting is None:
        return None
    if setting == "auto":
        import time

        logs = state_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        return logs / time.strftime(f"{stem}-%Y%m%dT%H%M%SZ.{suffix}", time.gmtime())
    return Path(setting)


def mcap_log_path(setting: str | None, state_dir: Path) -> Path | None:
    """``logging.mcap``: ``auto`` is ``<state_dir>/logs/flight-<UTC>.mcap``."""
    return run_log_path(setting, state_dir, "flight", "mcap")


def channels(n_thrusters: int, n_fins: int, n_escs: int = 0, n_servos: int = 0) -> list[Channel]:
    tick = {"t": "number", "tick": "number"}

    def kind(f: str) -> str:
        return "boolean" if f.endswith("online") else "number"

    esc = [Channel("/daemon/esc", "auv.daemon.esc",
                   {**tick, **{f"{f}_{i}": kind(f) for i in range(n_escs) for f in ESC_FIELDS}},
                   "DroneCAN ESC feedback: rpm, voltage V, current A, temperature K, errors, online")] if n_escs else []
    esc += [Channel("/daemon/servos", "auv.daemon.servos",
                    {**tick, **{f"{f}_{j}": kind(f) for j in range(n_servos) for f in SERVO_FIELDS}},
                    "DroneCAN servo feedback: position rad, force, speed, online")] if n_servos else []
    return esc + [
        Channel("/daemon/nav", "auv.daemon.nav", {**tick, **{c: "number" for c in STATE}},
                f"the nav state the daemon used; {UNITS}"),
        Channel("/daemon/reference", "auv.daemon.reference", {**tick, **{f"{c}_d": "number" for c in STATE}},
                f"the daemon's reference; {UNITS}"),
        Channel("/daemon/wrench", "auv.daemon.wrench", {**tick, "tau_u": "number", "tau_q": "number",
                "tau_r": "number"}, "demanded surge force N, pitch and yaw moments N m"),
        Channel("/daemon/actuators", "auv.daemon.actuators",
                {**tick, **{f"thrust_{i}": "number" for i in range(n_thrusters)},
                 **{f"fin_{i}": "number" for i in range(n_fins)}}, "commanded thrusts N, fin angles rad"),
        Channel("/daemon/estimates", "auv.daemon.estimates", {**tick, "estimate_ratio_min": "number",
                "estimate_ratio_max": "number"}, "adapted estimate / initial ratios"),
        Channel("/daemon/mode", "auv.daemon.mode", {**tick, "mode": "string", "armed": "boolean",
                "failsafe": "string", "faults": "number"},
                "mode, arming, failsafe and fault flags; one message per change"),
        Channel("/daemon/loop", "auv.daemon.loop", {**tick, "exec_s": "number", "jitter_s": "number",
                "mcap_enqueue_s": "number", "overruns": "number", "dropped": "number"},
                "the previous tick's execution time, wake-up jitter and MCAP hand-over [s]; overruns and "
                "MCAP samples dropped so far"),
        Channel("/events", "auv.events", {"t": "number", "level": "string", "logger": "string", "text": "string"},
                "the daemon's transitions"),
    ]


class LiveMcap:
    """An MCAP file written by a background thread from samples the control tick hands over."""

    def __init__(self, path: Path | str, n_thrusters: int, n_fins: int, clock_offset_ns: int,
                 capacity: int = QUEUE_CAPACITY, chunk_size: int = CHUNK_SIZE_BYTES, n_escs: int = 0,
                 n_servos: int = 0):
        self.path = Path(path)
        self.clock_offset_ns = int(clock_offset_ns)
        self.capacity = capacity
        self.dropped = 0          #: samples refused because the queue was full (or the writer failed)
        self.counts: dict[str, int] = {}  #: messages per topic (after close)
        self._queue: collections.deque[tuple] = collections.deque()
        self._failed = False
        self._fh = open(self.path, "wb")
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="auv-autopilot")
        self._ids = self._register(channels(n_thrusters, n_fins, n_escs, n_servos))
        self._counts = {topic: 0 for topic in self._ids}
        self._seq = 0
        self._last_mode: tuple | None = None
        self._truth: tuple[Any, list] = (None, [])  # (nominal, its parameter vectors): one per controller
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mcap-log", daemon=True)
        self._thread.start()

    # --- the control thread ----------------------------------------------------------------------
    def put(self, sample: tuple) -> bool:
        """Hand a sample over (see :data:`SAMPLE_FIELDS`); False (counted) if it was dropped.

        A deque's ``append`` is atomic under the GIL: no lock, nothing to wait for."""
        if self._failed or len(self._queue) >= self.capacity:
            self.dropped += 1
            return False
        self._queue.append(sample)
        return True

    def close(self) -> dict[str, int]:
        """Write what is queued, the summary and the footer; the message count per topic."""
        self._stop.set()
        self._thread.join()
        return self.counts

    # --- the writer thread -----------------------------------------------------------------------
    def _register(self, chans: list[Channel]) -> dict[str, int]:
        ids = {}
        for ch in chans:
            sid = self._writer.register_schema(name=ch.schema_name, encoding="jsonschema",
                                               data=json.dumps(ch.json_schema()).encode())
            ids[ch.topic] = self._writer.register_channel(topic=ch.topic, message_encoding="json", schema_id=sid)
        return ids

    def _run(self) -> None:
        try:
            while not self._stop.wait(DRAIN_PERIOD_S):
                self._drain()
            self._drain()
            self._writer.finish()
        except Exception as exc:  # noqa: BLE001 - a full disk must not take the daemon down: stop logging
            self._failed = True
            log.error("MCAP log %s: writing failed, no further samples are logged: %s", self.path, exc)
        finally:
            self._fh.close()
            self.counts = dict(self._counts)

    def _drain(self) -> None:
        q = self._queue
        while q:
            self._write_sample(q.popleft())
        self._fh.flush()  # what is written reaches the OS: a crash of the process loses only the open chunk

    def _write_sample(self, s: tuple) -> None:
        log_ns = self.clock_offset_ns + int(round(s[0] * 1e9))
        for topic, data in self._messages(s):
            self._writer.add_message(channel_id=self._ids[topic], log_time=log_ns, publish_time=log_ns,
                                     sequence=self._seq, data=orjson.dumps(data))
            self._counts[topic] += 1
            self._seq += 1

    def _messages(self, s: tuple) -> Iterator[tuple[str, dict[str, Any]]]:
        (t, tick, mode, armed, failsafe, faults, nav, ref, tau, thrusts, fins, est, events, exec_s, jitter_s,
         enqueue_s, overruns) = s[:17]
        head = {"t": t, "tick": tick}
        actuators = s[17] if len(s) > 17 else None
        if actuators is not None and "/daemon/esc" in self._ids:
            yield "/daemon/esc", {**head, **esc_values(actuators.escs)}
        if actuators is not None and "/daemon/servos" in self._ids:
            yield "/daemon/servos", {**head, **servo_values(actuators.servos)}
        if nav is not None:
            yield "/daemon/nav", {**head, **dict(zip(STATE, _finite(nav)))}
        if ref is not None:
            yield "/daemon/reference", {**head, **{f"{c}_d": v for c, v in zip(STATE, _finite(ref))}}
        yield "/daemon/wrench", {**head, **dict(zip(("tau_u", "tau_q", "tau_r"), _finite(tau)))}
        yield "/daemon/actuators", {**head, **{f"thrust_{i}": v for i, v in enumerate(_finite(thrusts))},
                                    **{f"fin_{i}": v for i, v in enumerate(_finite(fins))}}
        if est is not None:
            ratios = self._ratios(est)
            yield "/daemon/estimates", {**head, "estimate_ratio_min": min(ratios), "estimate_ratio_max": max(ratios)}
        if (mode, armed, failsafe, faults) != self._last_mode:
            self._last_mode = (mode, armed, failsafe, faults)
            yield "/daemon/mode", {**head, "mode": mode, "armed": bool(armed), "failsafe": failsafe or "",
                                   "faults": faults}
        yield "/daemon/loop", {**head, "exec_s": exec_s, "jitter_s": jitter_s, "mcap_enqueue_s": enqueue_s,
                               "overruns": overruns, "dropped": self.dropped}
        for text in events:
            yield "/events", {"t": t, "level": "INFO", "logger": "autopilot", "text": str(text)}


    def _ratios(self, est: tuple) -> list[float]:
        """Adapted / nominal parameter ratios, as ``AdaptiveController.estimate_ratios``."""
        nominal, *hats = est
        if self._truth[0] is not nominal:
            from autopilot.core.controller import true_parameter_vectors

            self._truth = (nominal, true_parameter_vectors(nominal))
        return [h / t for hat, truth in zip(hats, self._truth[1]) for h, t in zip(hat, truth)]


def esc_values(escs) -> dict[str, Any]:
    """The ``/daemon/esc`` (and flight log) fields of EscTelemetry entries, NaN as None."""
    out: dict[str, Any] = {}
    for i, e in enumerate(escs):
        v, a, k = _finite((e.voltage_v, e.current_a, e.temperature_k))
        out.update({f"rpm_{i}": int(e.rpm), f"voltage_{i}": v, f"current_{i}": a, f"temperature_{i}": k,
                    f"errors_{i}": e.error_count, f"online_{i}": bool(e.online)})
    return out


def servo_values(servos) -> dict[str, Any]:
    """The ``/daemon/servos`` (and flight log) fields of ServoTelemetry entries, NaN as None."""
    out: dict[str, Any] = {}
    for j, s in enumerate(servos):
        pos, force, speed = _finite((s.position, s.force, s.speed))
        out.update({f"servo_position_{j}": pos, f"servo_force_{j}": force, f"servo_speed_{j}": speed,
                    f"servo_online_{j}": bool(s.online)})
    return out


def _finite(values) -> list[float | None]:
    """JSON has no NaN or infinity: such a value becomes null."""
    return [float(v) if v - v == 0 else None for v in values]


def read_unfinished(path: Path | str) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """(topic, log time ns, message) of a file whose writer never finished (a crash), up to the last
    complete chunk; the streaming reader stops at the truncated record."""
    from mcap.exceptions import McapError
    from mcap.records import Channel as ChannelRecord
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, ChannelRecord):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    yield topics[rec.channel_id], rec.log_time, json.loads(rec.data)
        except (McapError, EOFError, ValueError):
            return
