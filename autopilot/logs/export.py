"""``auv-log export RUNDIR``: one MCAP file from the logs of a run (simulator, SIL or daemon).

What is read, if present in RUNDIR, and the topics it becomes:

============================  =================================================================
``timeseries.csv``            ``/plant/state`` (true state x..r), ``/nav/state`` (x_nav..r_nav,
                              what the controller was given), ``/reference`` (x_d..r_d),
                              ``/wrench/demanded`` (tau_u, tau_q, tau_r), ``/timeseries/other``
``flight_log.csv``            ``/daemon/mode`` (mode, armed, failsafe, faults; on every change),
                              ``/daemon/reference``, ``/daemon/wrench``, ``/daemon/estimates``,
                              ``/daemon/other``
``can.log`` (candump -L)      ``/can/<MESSAGE>`` per DBC message, decoded signals in SI units
                              (the actuator commands are ``/can/CMD_THRUST_A`` ... ``CMD_FIN``);
                              ``/can/undecodable`` for frames the DBC does not decode
``mavlink.tlog``              ``/mavlink/<MESSAGE>`` per MAVLink message type
``daemon.log``                ``/events`` (level, logger, text)
============================  =================================================================

The clock: every record is placed on the run's simulation / navigation time ``t`` (seconds), the
time the CSV files are written in. The wall-clock sources (the CAN capture, the tlog, the daemon
log) are mapped onto it through the bus itself: each ``NAV_TIME`` frame carries the nav time it
is valid for, so the capture gives pairs (wall time, nav time), and every wall-clock record is
interpolated between them (in lock-step SIL nav time runs faster than the wall clock). The file's
absolute times are ``wall time of the first NAV_TIME frame - its nav time + t``, so a viewer shows
the real date of a SIL run; a run without a CAN capture starts at the UNIX epoch.
"""

from __future__ import annotations

import csv
import math
import re
from datetime import datetime
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from autopilot.logs.mcap_file import Channel, Record, write_mcap

STATE = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
UNITS = "m, rad, m/s, rad/s (NED position, pitch, yaw; body surge, sway, heave velocities; pitch, yaw rates)"
WRENCH = ("tau_u", "tau_q", "tau_r")


class RunClock:
    """Wall-clock seconds -> run seconds, from (wall, nav time) pairs; identity offset if none."""

    def __init__(self, wall: list[float], nav: list[float]) -> None:
        self.wall, self.nav = np.asarray(wall, float), np.asarray(nav, float)
        self.epoch_s = float(self.wall[0] - self.nav[0]) if len(self.wall) else 0.0

    def run_time(self, wall_s: float) -> float:
        if len(self.wall) == 0:
            return wall_s - self.epoch_s
        if len(self.wall) == 1:
            return float(self.nav[0] + (wall_s - self.wall[0]))
        return float(np.interp(wall_s, self.wall, self.nav))

    def ns(self, run_s: float) -> int:
        return int(round((self.epoch_s + run_s) * 1e9))


def _number(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _csv_rows(path: Path) -> tuple[list[str], Iterator[dict[str, str]]]:
    fh = open(path, newline="")
    reader = csv.DictReader(fh)
    return list(reader.fieldnames or []), reader


def _pick(row: dict[str, str], cols: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {"t": _number(row["t"])}
    for c in cols:
        out[c] = _number(row.get(c, ""))
    return out


def _csv_channels(prefix: str, header: list[str], groups: dict[str, tuple[list[str], str]]) -> list[Channel]:
    chans = []
    for topic, (cols, desc) in groups.items():
        if cols:
            fields = {"t": "number", **{c: "number" for c in cols}}
            chans.append(Channel(topic, f"auv{topic.replace('/', '.')}", fields, desc))
    return chans


def timeseries_source(path: Path, clock: RunClock) -> tuple[list[Channel], list[Record]]:
    header, rows = _csv_rows(path)
    used = {"t"}
    groups: dict[str, tuple[list[str], str]] = {}
    for topic, cols, desc in (
            ("/plant/state", [c for c in STATE if c in header], f"the plant's true state; {UNITS}"),
            ("/nav/state", [f"{c}_nav" for c in STATE if f"{c}_nav" in header], f"the navigation solution the controller was given; {UNITS}"),
            ("/reference", [f"{c}_d" for c in STATE if f"{c}_d" in header], f"the reference trajectory; {UNITS}"),
            ("/wrench/demanded", [c for c in WRENCH if c in header], "surge force N, pitch and yaw moments N m")):
        groups[topic] = (cols, desc)
        used.update(cols)
    groups["/timeseries/other"] = ([c for c in header if c not in used], "further columns of timeseries.csv")
    chans = _csv_channels("", header, groups)
    recs = []
    picks = [(ch.topic, [c for c in ch.fields if c != "t"]) for ch in chans]  # once, not per row
    for seq, row in enumerate(rows):
        t = _number(row["t"])
        if t is None:
            continue
        ns = clock.ns(t)
        for topic, cols in picks:
            recs.append(Record(ns, seq, topic, _pick(row, cols)))
    return chans, recs


def flight_log_source(path: Path, clock: RunClock) -> tuple[list[Channel], list[Record]]:
    header, rows = _csv_rows(path)
    mode_cols = [c for c in ("mode", "armed", "failsafe", "faults") if c in header]
    groups = {
        "/daemon/reference": ([f"{c}_d" for c in STATE if f"{c}_d" in header], f"the daemon's reference; {UNITS}"),
        "/daemon/wrench": ([c for c in WRENCH if c in header], "demanded surge force N, pitch and yaw moments N m"),
        "/daemon/estimates": ([c for c in header if c.startswith("estimate")], "adapted estimate / initial ratios"),
    }
    used = {"t", "tick", *mode_cols, *(c for cols, _ in groups.values() for c in cols)}
    groups["/daemon/other"] = ([c for c in header if c not in used], "further columns of flight_log.csv")
    chans = _csv_channels("", header, groups)
    mode_ch = Channel("/daemon/mode", "auv.daemon.mode", {"t": "number", "tick": "number", "mode": "string",
                      "armed": "boolean", "failsafe": "string", "faults": "number"},
                      "mode, arming, failsafe and fault flags; one message per change")
    recs, last = [], None
    picks = [(ch.topic, [c for c in ch.fields if c != "t"]) for ch in chans]  # once, not per row
    for seq, row in enumerate(rows):
        t = _number(row["t"])
        if t is None:
            continue
        for topic, cols in picks:
            recs.append(Record(clock.ns(t), seq, topic, _pick(row, cols)))
        state = tuple(row.get(c, "") for c in mode_cols)
        if state != last:
            last = state
            recs.append(Record(clock.ns(t), seq, mode_ch.topic, {
                "t": t, "tick": _number(row.get("tick", "")), "mode": row.get("mode", ""),
                "armed": row.get("armed", "") == "1", "failsafe": row.get("failsafe", ""),
                "faults": _number(row.get("faults", ""))}))
    return chans + [mode_ch], recs


def _candump_frames(path: Path) -> Iterator[tuple[float, int, bytes]]:
    """(wall s, arbitration id, data) of every frame of a candump -L file; error frames skipped."""
    pat = re.compile(r"^\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)")
    with open(path) as fh:
        for line in fh:
            m = pat.match(line)
            if m:
                yield float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))


def can_clock(path: Path) -> RunClock:
    """The (wall, nav time) pairs of a capture's NAV_TIME frames."""
    from autopilot.links.can.protocol import DBC_PATH
    import cantools

    msg = cantools.database.load_file(str(DBC_PATH)).get_message_by_name("NAV_TIME")
    wall, nav = [], []
    for w, fid, data in _candump_frames(path):
        if fid == msg.frame_id:
            try:
                nav_t = float(msg.decode(data, decode_choices=False)["TimeOfValidity"])
            except Exception:   # a corrupt frame (fault injection) carries no time worth trusting
                continue
            if not nav or nav_t >= nav[-1]:
                wall.append(w)
                nav.append(nav_t)
    return RunClock(wall, nav)


def can_source(path: Path, clock: RunClock) -> tuple[list[Channel], list[Record]]:
    from autopilot.links.can.protocol import DBC_PATH
    import cantools

    db = cantools.database.load_file(str(DBC_PATH))
    by_id = {m.frame_id: m for m in db.messages}
    chans = {m.frame_id: Channel(f"/can/{m.name}", f"auv.can.{m.name}",
                                 {"t": "number", **{s.name: "number" for s in m.signals}},
                                 f"CAN frame 0x{m.frame_id:X} decoded with auv.dbc; "
                                 + ", ".join(f"{s.name} [{s.unit}]" for s in m.signals if s.unit))
             for m in db.messages}
    bad = Channel("/can/undecodable", "auv.can.undecodable",
                  {"t": "number", "id": "number", "data_hex": "string", "reason": "string"},
                  "frames the DBC does not decode (unknown id, wrong length, out of range), and DroneCAN "
                  "frames rejected (reason: the reassembler's)")
    dronecan = DroneCanFrames()
    recs = []
    for seq, (w, fid, data) in enumerate(_candump_frames(path)):
        t = clock.run_time(w)
        m = by_id.get(fid)
        if m is None and fid > 0x7FF:  # a 29-bit identifier: DroneCAN (actuator_protocol: dronecan)
            topic, values = dronecan.feed(fid, data, w)
            if topic is not None:
                recs.append(Record(clock.ns(t), seq, topic, {"t": t, **values}))
            continue
        try:
            if m is None:
                raise ValueError("unknown frame id")
            sig = m.decode(data, decode_choices=False, scaling=True)
            recs.append(Record(clock.ns(t), seq, chans[fid].topic,
                               {"t": t, **{k: float(v) for k, v in sig.items()}}))
        except Exception as exc:   # cantools raises several types for a frame it cannot decode
            recs.append(Record(clock.ns(t), seq, bad.topic, {"t": t, "id": fid, "data_hex": data.hex(),
                                                              "reason": str(exc)[:200]}))
    return list(chans.values()) + [bad] + dronecan.channels(), recs


class DroneCanFrames:
    """Decodes the DroneCAN transfers of a bus log into ``/can/dronecan/<type>`` records."""

    def __init__(self) -> None:
        from autopilot.links.can.dronecan.codec import Reassembler
        from autopilot.links.can.dronecan.messages import LOG_TYPES

        self.types = LOG_TYPES
        self.rx = Reassembler({key: sig for key, (_, sig, _, _) in LOG_TYPES.items()})

    def channels(self) -> list[Channel]:
        return [Channel(f"/can/dronecan/{name}", f"auv.can.dronecan.{name}",
                        {"t": "number", "source": "number", **fields},
                        f"DroneCAN uavcan.equipment/protocol {name} transfers (source: the sending node ID)")
                for name, _, _, fields in self.types.values()]

    def feed(self, fid: int, data: bytes, wall_s: float) -> tuple[str | None, dict]:
        """The topic and values of a transfer this frame completes; ``/can/undecodable`` for a frame
        the reassembler rejects; (None, {}) for a frame inside a transfer."""
        before = dict(self.rx.rejected)
        done = self.rx.feed(fid, data, wall_s)
        if done is None:
            reason = next((k for k, v in self.rx.rejected.items() if v != before[k]), None)
            if reason is None:
                return None, {}
            return "/can/undecodable", {"id": fid, "data_hex": data.hex(), "reason": f"DroneCAN {reason}"}
        meta, payload = done
        name, _, decode, _ = self.types[(meta.dtid, meta.service)]
        try:
            values = {k: _json_value(v) for k, v in decode(payload).items()}
        except ValueError as exc:  # a payload too short for its type
            return "/can/undecodable", {"id": fid, "data_hex": payload.hex(), "reason": f"DroneCAN {exc}"}
        return f"/can/dronecan/{name}", {"source": meta.source, **values}


def _json_value(v: Any) -> Any:
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    return v


def tlog_source(path: Path, clock: RunClock) -> tuple[list[Channel], list[Record]]:
    from mission.mavlink2 import mavutil

    conn = mavutil.mavlink_connection(str(path), notimestamps=False)
    chans: dict[str, Channel] = {}
    recs = []
    seq = 0
    while True:
        msg = conn.recv_match(blocking=False)
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "BAD_DATA":
            continue
        data = {k: _json_value(v) for k, v in msg.to_dict().items() if k != "mavpackettype"}
        if kind not in chans:
            chans[kind] = Channel(f"/mavlink/{kind}", f"mavlink.{kind}", {
                "t": "number", **{k: ("string" if isinstance(v, str) else "array" if isinstance(v, list)
                                      else "number") for k, v in data.items()}},
                f"MAVLink {kind} as the tlog recorded it (units as in the MAVLink common message set)")
        t = clock.run_time(msg._timestamp)
        recs.append(Record(clock.ns(t), seq, chans[kind].topic, {"t": t, **data}))
        seq += 1
    return list(chans.values()), recs


def daemon_log_source(path: Path, clock: RunClock) -> tuple[list[Channel], list[Record]]:
    pat = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d),(\d{3}) (\S+) (\w+) (.*)$")
    ch = Channel("/events", "auv.events", {"t": "number", "level": "string", "logger": "string", "text": "string"},
                 "the daemon's log lines")
    recs = []
    for seq, line in enumerate(path.read_text(errors="replace").splitlines()):
        m = pat.match(line)
        if not m:
            continue
        wall = datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S").timestamp() + int(m.group(2)) / 1e3
        t = clock.run_time(wall)
        recs.append(Record(clock.ns(t), seq, ch.topic, {"t": t, "level": m.group(4), "logger": m.group(3),
                                                        "text": m.group(5)}))
    return [ch], recs


SOURCES = (("timeseries.csv", timeseries_source), ("flight_log.csv", flight_log_source), ("can.log", can_source),
           ("mavlink.tlog", tlog_source), ("daemon.log", daemon_log_source))


def export_run(run_dir: Path | str, out: Path | str, progress=None) -> dict[str, int]:
    """Write every log of ``run_dir`` into the MCAP file ``out``; the message count per topic.

    ``progress(text)`` (None: silent) is told each log as it is read. Raises FileNotFoundError if
    the folder holds none of the known logs.
    """
    run_dir = Path(run_dir)
    present = [(run_dir / name, fn) for name, fn in SOURCES if (run_dir / name).exists()]
    if not present:
        raise FileNotFoundError(f"{run_dir}: none of {', '.join(n for n, _ in SOURCES)}")
    clock = can_clock(run_dir / "can.log") if (run_dir / "can.log").exists() else RunClock([], [])
    channels: list[Channel] = []
    records: list[Record] = []
    for offset, (path, fn) in enumerate(present):
        if progress is not None:
            progress(f"reading {path.name} ({offset + 1}/{len(present)})")
        chans, recs = fn(path, clock)
        channels += chans
        # sources interleave at equal times in the order above; seq keeps each source's own order
        records += [Record(r.log_time_ns, offset * 10**9 + r.seq, r.topic, r.data) for r in recs]
    if progress is not None:
        progress(f"writing {len(records)} messages")
    return write_mcap(out, channels, records)
