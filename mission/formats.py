"""Mission files: QGC WPL 110 text, QGroundControl ``.plan`` JSON and a readable YAML of our own.

All three hold the same :class:`mission.model.Mission` (the mission list) and convert into one another
without loss: ``parse_X(format_X(m))`` gives ``m`` back, field by field (NaN == NaN).

QGC WPL 110: one tab-separated line per item ``seq current frame command p1 p2 p3 p4 x y z
autocontinue`` (x/y degrees in global frames, metres in local ones). Line 0 is item 0 (this vehicle
has no separate home item).

``.plan``: QGroundControl's JSON; ``mission.items`` are ``SimpleItem`` with 7 params (NaN as null);
``plannedHomePosition`` is the origin.

YAML (``format: auv-mission/1``)::

    items:
      - speed: 1.5                                   # DO_CHANGE_SPEED (ground speed, m/s)
      - waypoint: {north: 0, east: 40, depth: 5, radius: 4}   # LOCAL_NED, metres from the origin
      - waypoint: {lat: 43.1, lon: 5.2, depth: 10}   # GLOBAL_RELATIVE_ALT_INT, altitude = -depth
      - waypoint: {north: 40, east: 40, depth: 5, radius: 8, hold: 20}  # hold 20 s inside 8 m
      - loiter: {north: 0, east: 80, depth: 5, radius: 20, turns: 2}    # NAV_LOITER_TURNS
      - loiter: {north: 0, east: 80, depth: 5, radius: -20, time: 60}   # NAV_LOITER_TIME, ccw
      - loiter: {north: 0, east: 80, depth: 5}       # NAV_LOITER_UNLIM, default radius, clockwise
      - delay: 10                                    # NAV_DELAY [s]
      - jump: {to: 1, repeat: 2}                     # DO_JUMP: items 1.. flown 3 times
      - return: true                                 # NAV_RETURN_TO_LAUNCH: nearest rally point or origin
      - raw: {command: 16, frame: 6, params: [0, 4, 0, null], x: 43.1, y: 5.2, z: -10}

``radius`` is param2 of a waypoint (0 or absent = the vehicle's default acceptance radius) and
param3 of a loiter (0 or absent = the configured loiter radius; negative = counter-clockwise);
``yaw`` (param4), ``hold`` (param1) and ``pass`` (param3, the pass radius) of a waypoint are
optional; a loiter's position takes the same keys as a waypoint's; ``autocontinue: false`` may be
added to any item. An optional
top-level ``origin: {lat: .., lon: .., alt: ..}`` documents the origin the mission was planned for
(``auv-mission validate`` uses it); it is not sent to the vehicle, whose origin is configured.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import yaml

from mission import model as mm

FRAME_NAMES = {
    mm.MAV_FRAME_GLOBAL: "global",
    mm.MAV_FRAME_LOCAL_NED: "local_ned",
    mm.MAV_FRAME_MISSION: "mission",
    mm.MAV_FRAME_GLOBAL_RELATIVE_ALT: "global_relative",
    mm.MAV_FRAME_GLOBAL_INT: "global_int",
    mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "global_relative_int",
}
FRAME_BY_NAME = {v: k for k, v in FRAME_NAMES.items()}


class FormatError(ValueError):
    """A file that cannot be read as a mission; the message says where."""


# --------------------------------------------------------------------------------- QGC WPL 110
def format_wpl(mission: mm.Mission) -> str:
    lines = ["QGC WPL 110"]
    for seq, it in enumerate(mission.items):
        vals = [it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z]
        lines.append("\t".join([str(seq), "1" if seq == 0 else "0", str(it.frame), str(it.command)]
                               + [_num(v) for v in vals] + [str(int(it.autocontinue))]))
    return "\n".join(lines) + "\n"


def _num(v: float) -> str:
    return "nan" if math.isnan(v) else repr(float(v))


def parse_wpl(text: str, mission_type: int = mm.MISSION_TYPE_MISSION) -> mm.Mission:
    lines = [ln for ln in text.splitlines()]
    if not lines or not lines[0].strip().startswith("QGC WPL 110"):
        raise FormatError("line 1: not a QGC WPL 110 file (missing header)")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        f = line.split()
        if len(f) != 12:
            raise FormatError(f"line {n}: expected 12 fields, got {len(f)}")
        try:
            seq, _cur, frame, cmd = (int(v) for v in f[:4])
            vals = [float(v) for v in f[4:11]]
            ac = int(float(f[11]))
        except ValueError as e:
            raise FormatError(f"line {n}: {e}") from None
        if seq != len(items):
            raise FormatError(f"line {n}: sequence {seq}, expected {len(items)}")
        items.append(mm.MissionItem(cmd, frame, *vals, autocontinue=bool(ac), mission_type=mission_type))
    return mm.Mission(tuple(items), mission_type)


# --------------------------------------------------------------------------------- QGC .plan
def format_plan(mission: mm.Mission, origin: mm.Origin | None = None, cruise_speed: float = 1.5) -> str:
    o = origin or mm.Origin()
    items = []
    for seq, it in enumerate(mission.items):
        items.append({
            "type": "SimpleItem", "autoContinue": bool(it.autocontinue), "command": it.command,
            "doJumpId": seq + 1, "frame": it.frame,
            "params": [None if math.isnan(v) else v for v in
                       (it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z)],
        })
    doc = {
        "fileType": "Plan", "version": 1, "groundStation": "auv-mission",
        "mission": {"version": 2, "firmwareType": 0, "vehicleType": 12, "cruiseSpeed": cruise_speed,
                    "hoverSpeed": cruise_speed, "plannedHomePosition": [o.lat_deg, o.lon_deg, o.alt_m],
                    "items": items},
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def parse_plan(text: str) -> mm.Mission:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise FormatError(f"not JSON: {e}") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise FormatError("not a QGroundControl plan (fileType is not 'Plan')")
    try:
        raw_items = doc["mission"]["items"]
    except (KeyError, TypeError):
        raise FormatError("plan has no mission.items") from None
    items = []
    for n, d in enumerate(raw_items):
        if not isinstance(d, dict) or d.get("type") != "SimpleItem":
            raise FormatError(f"mission item {n}: only SimpleItem is supported (got {d.get('type')!r})"
                              if isinstance(d, dict) else f"mission item {n}: not an object")
        try:
            p = [math.nan if v is None else float(v) for v in d["params"]]
            if len(p) != 7:
                raise ValueError(f"{len(p)} params, expected 7")
            items.append(mm.MissionItem(int(d["command"]), int(d["frame"]), *p,
                                        autocontinue=bool(d.get("autoContinue", True))))
        except (KeyError, TypeError, ValueError) as e:
            raise FormatError(f"mission item {n}: {e}") from None
    return mm.Mission(tuple(items))


def plan_home(text: str) -> mm.Origin | None:
    try:
        h = json.loads(text)["mission"]["plannedHomePosition"]
        return mm.Origin(float(h[0]), float(h[1]), float(h[2]) if len(h) > 2 else 0.0)
    except (KeyError, TypeError, ValueError, IndexError):
        return None


# --------------------------------------------------------------------------------- YAML
def _is_speed(it: mm.MissionItem) -> bool:
    return (it.command == mm.CMD_DO_CHANGE_SPEED and it.frame == mm.MAV_FRAME_MISSION and it.param1 == 1.0
            and it.param3 == -1.0 and it.param4 == 0.0 and it.x == 0 and it.y == 0 and it.z == 0
            and math.isfinite(it.param2))


def _is_return(it: mm.MissionItem) -> bool:
    return (it.command == mm.CMD_NAV_RETURN_TO_LAUNCH and it.frame == mm.MAV_FRAME_MISSION
            and all(v == 0 for v in (it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z)))


def _is_waypoint(it: mm.MissionItem) -> bool:
    return (it.command == mm.CMD_NAV_WAYPOINT and it.frame in mm.NAV_FRAMES
            and all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.x, it.y, it.z))
            and not math.isinf(it.param4))


def _is_loiter(it: mm.MissionItem) -> bool:
    return (it.command in mm.LOITER_COMMANDS and it.frame in mm.NAV_FRAMES and it.param2 == 0 and it.param4 == 0
            and all(math.isfinite(v) for v in (it.param1, it.param3, it.x, it.y, it.z))
            and (it.command != mm.CMD_NAV_LOITER_UNLIM or it.param1 == 0))


def _is_delay(it: mm.MissionItem) -> bool:
    return (it.command == mm.CMD_NAV_DELAY and it.frame == mm.MAV_FRAME_MISSION and math.isfinite(it.param1)
            and all(v == 0 for v in (it.param2, it.param3, it.param4, it.x, it.y, it.z)))


def _is_jump(it: mm.MissionItem) -> bool:
    return (it.command == mm.CMD_DO_JUMP and it.frame == mm.MAV_FRAME_MISSION
            and all(math.isfinite(v) and v == int(v) for v in (it.param1, it.param2))
            and all(v == 0 for v in (it.param3, it.param4, it.x, it.y, it.z)))


def _yaml_position(it: mm.MissionItem) -> dict[str, Any]:
    w: dict[str, Any] = {}
    if it.frame == mm.MAV_FRAME_LOCAL_NED:
        w.update(north=it.x, east=it.y, depth=it.z)
    else:
        w.update(lat=it.x, lon=it.y)
        if it.frame in mm.AMSL_FRAMES:
            w["alt"] = it.z
        else:
            w["depth"] = -it.z
        if it.frame != mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
            w["frame"] = FRAME_NAMES[it.frame]
    return w


def _yaml_item(it: mm.MissionItem) -> dict:
    if _is_loiter(it):
        w = _yaml_position(it)
        if it.param3 != 0:
            w["radius"] = it.param3
        if it.command == mm.CMD_NAV_LOITER_TURNS:
            w["turns"] = it.param1
        elif it.command == mm.CMD_NAV_LOITER_TIME:
            w["time"] = it.param1
        d: dict[str, Any] = {"loiter": w}
    elif _is_delay(it):
        d = {"delay": it.param1}
    elif _is_jump(it):
        d = {"jump": {"to": int(it.param1), "repeat": int(it.param2)}}
    elif _is_speed(it):
        d: dict[str, Any] = {"speed": it.param2}
    elif _is_return(it):
        d = {"return": True}
    elif _is_waypoint(it):
        w = _yaml_position(it)
        w["radius"] = it.param2
        if it.param1 != 0:
            w["hold"] = it.param1
        if not math.isnan(it.param4):
            w["yaw"] = it.param4
        if it.param3 != 0:
            w["pass"] = it.param3
        d = {"waypoint": w}
    else:
        d = {"raw": {"command": it.command, "frame": it.frame,
                     "params": [None if math.isnan(v) else v for v in (it.param1, it.param2, it.param3, it.param4)],
                     "x": it.x, "y": it.y, "z": it.z}}
    if not it.autocontinue:
        d["autocontinue"] = False
    return d


def format_yaml(mission: mm.Mission, comment: str | None = None, sections: dict[str, Any] | None = None) -> str:
    """The YAML mission; ``sections``: more top-level keys before the items, which no vehicle reads (a
    survey's polygon: :mod:`mission.survey_file`)."""
    doc: dict[str, Any] = {"format": "auv-mission/1", **(sections or {})}
    doc["items"] = [_yaml_item(it) for it in mission.items]
    head = "".join(f"# {line}\n" for line in comment.splitlines()) if comment else ""
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def _f(d: dict, key: str, default: float | None = None, where: str = "") -> float:
    if key not in d or d[key] is None:
        if default is None:
            raise FormatError(f"{where}: missing '{key}'")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{where}: '{key}' must be a number, got {v!r}")
    return float(v)


def parse_yaml(text: str) -> mm.Mission:
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise FormatError(f"not YAML: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("items"), list):
        raise FormatError("YAML mission needs a top-level 'items' list")
    fmt = doc.get("format", "auv-mission/1")
    if fmt != "auv-mission/1":
        raise FormatError(f"unknown format {fmt!r} (expected auv-mission/1)")
    items = []
    for n, d in enumerate(doc["items"]):
        where = f"item {n}"
        if not isinstance(d, dict):
            raise FormatError(f"{where}: expected a mapping")
        ac = d.get("autocontinue", True)
        if not isinstance(ac, bool):
            raise FormatError(f"{where}: autocontinue must be true or false")
        kinds = [k for k in KINDS if k in d]
        extra = set(d) - set(KINDS) - {"autocontinue"}
        if len(kinds) != 1 or extra:
            raise FormatError(f"{where}: expected exactly one of {', '.join(KINDS)}"
                              + (f" (unknown keys {sorted(extra)})" if extra else ""))
        k = kinds[0]
        if k == "speed":
            it = mm.MissionItem(mm.CMD_DO_CHANGE_SPEED, mm.MAV_FRAME_MISSION, 1.0, _f(d, "speed", where=where),
                                -1.0, 0.0, 0.0, 0.0, 0.0)
        elif k == "return":
            if d["return"] is not True:
                raise FormatError(f"{where}: write 'return: true'")
            it = mm.MissionItem(mm.CMD_NAV_RETURN_TO_LAUNCH, mm.MAV_FRAME_MISSION)
        elif k in ("loiter", "delay", "jump"):
            it = _PARSERS[k](d[k], where)
        elif k == "waypoint":
            w = d["waypoint"]
            if not isinstance(w, dict):
                raise FormatError(f"{where}: waypoint must be a mapping")
            allowed = {"north", "east", "depth", "lat", "lon", "alt", "frame", "radius", "hold", "yaw", "pass"}
            if set(w) - allowed:
                raise FormatError(f"{where}: unknown waypoint keys {sorted(set(w) - allowed)}")
            radius, hold = _f(w, "radius", 0.0, where), _f(w, "hold", 0.0, where)
            yaw = _f(w, "yaw", math.nan, where)
            frame, x, y, z = _parse_position(w, where)
            it = mm.MissionItem(mm.CMD_NAV_WAYPOINT, frame, hold, radius, _f(w, "pass", 0.0, where), yaw, x, y, z)
        else:
            r = d["raw"]
            if not isinstance(r, dict):
                raise FormatError(f"{where}: raw must be a mapping")
            p = r.get("params", [0, 0, 0, 0])
            if not isinstance(p, list) or len(p) != 4:
                raise FormatError(f"{where}: raw params must be a list of 4 numbers (null = NaN)")
            try:
                pf = [math.nan if v is None else float(v) for v in p]
                it = mm.MissionItem(int(r["command"]), int(r["frame"]), *pf, _f(r, "x", 0.0, where),
                                    _f(r, "y", 0.0, where), _f(r, "z", 0.0, where))
            except (KeyError, TypeError, ValueError) as e:
                raise FormatError(f"{where}: {e}") from None
        if not ac:
            from dataclasses import replace
            it = replace(it, autocontinue=False)
        items.append(it)
    return mm.Mission(tuple(items))


KINDS = ("speed", "waypoint", "loiter", "delay", "jump", "return", "raw")


def _parse_position(w: dict, where: str) -> tuple[int, float, float, float]:
    """(frame, x, y, z) of a YAML position: north/east/depth (LOCAL_NED) or lat/lon with depth or alt."""
    if "north" in w or "east" in w:
        if "lat" in w or "lon" in w or "alt" in w or "frame" in w:
            raise FormatError(f"{where}: mix of north/east and lat/lon")
        return (mm.MAV_FRAME_LOCAL_NED, _f(w, "north", where=where), _f(w, "east", where=where),
                _f(w, "depth", where=where))
    fname = w.get("frame", "global_relative_int")
    if fname not in FRAME_BY_NAME or FRAME_BY_NAME[fname] not in mm.GLOBAL_FRAMES:
        raise FormatError(f"{where}: frame must be one of "
                          f"{sorted(n for n, f in FRAME_BY_NAME.items() if f in mm.GLOBAL_FRAMES)}")
    frame = FRAME_BY_NAME[fname]
    if frame in mm.AMSL_FRAMES:
        if "depth" in w:
            raise FormatError(f"{where}: frame {fname} takes 'alt' (AMSL), not 'depth'")
        z = _f(w, "alt", where=where)
    else:
        if "alt" in w:
            raise FormatError(f"{where}: frame {fname} takes 'depth'")
        z = -_f(w, "depth", where=where)
    return frame, _f(w, "lat", where=where), _f(w, "lon", where=where), z


def _parse_loiter(w, where: str) -> mm.MissionItem:
    if not isinstance(w, dict):
        raise FormatError(f"{where}: loiter must be a mapping")
    allowed = {"north", "east", "depth", "lat", "lon", "alt", "frame", "radius", "turns", "time"}
    if set(w) - allowed:
        raise FormatError(f"{where}: unknown loiter keys {sorted(set(w) - allowed)}")
    if "turns" in w and "time" in w:
        raise FormatError(f"{where}: a loiter takes turns or time, not both")
    frame, x, y, z = _parse_position(w, where)
    cmd, p1 = mm.CMD_NAV_LOITER_UNLIM, 0.0
    if "turns" in w:
        cmd, p1 = mm.CMD_NAV_LOITER_TURNS, _f(w, "turns", where=where)
    elif "time" in w:
        cmd, p1 = mm.CMD_NAV_LOITER_TIME, _f(w, "time", where=where)
    return mm.MissionItem(cmd, frame, p1, 0.0, _f(w, "radius", 0.0, where), 0.0, x, y, z)


def _parse_delay(v, where: str) -> mm.MissionItem:
    return mm.MissionItem(mm.CMD_NAV_DELAY, mm.MAV_FRAME_MISSION, _f({"delay": v}, "delay", where=where))


def _parse_jump(j, where: str) -> mm.MissionItem:
    if not isinstance(j, dict) or set(j) - {"to", "repeat"} or "to" not in j:
        raise FormatError(f"{where}: write 'jump: {{to: ITEM, repeat: COUNT}}'")
    return mm.MissionItem(mm.CMD_DO_JUMP, mm.MAV_FRAME_MISSION, _f(j, "to", where=where),
                          _f(j, "repeat", 1.0, where))


_PARSERS = {"loiter": _parse_loiter, "delay": _parse_delay, "jump": _parse_jump}


def file_origin(path: Path | str) -> mm.Origin | None:
    """The origin a file states, if any: ``plannedHomePosition`` of a .plan, ``origin: {lat, lon, alt}``
    of a YAML mission. WPL files state none."""
    p = Path(path)
    try:
        text = p.read_text()
        fmt = detect_format(p, text)
    except (OSError, FormatError):
        return None
    if fmt == "plan":
        return plan_home(text)
    if fmt == "yaml":
        try:
            o = yaml.safe_load(text).get("origin")
            return mm.Origin(float(o["lat"]), float(o["lon"]), float(o.get("alt", 0.0))) if o else None
        except (yaml.YAMLError, AttributeError, KeyError, TypeError, ValueError):
            return None
    return None


# --------------------------------------------------------------------------------- files
FORMATS = ("wpl", "plan", "yaml")


def detect_format(path: Path | str, text: str | None = None) -> str:
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix in (".plan", ".json"):
        return "plan"
    if suffix in (".txt", ".waypoints", ".wpl", ".mission"):
        return "wpl"
    if text is not None:
        s = text.lstrip()
        if s.startswith("QGC WPL"):
            return "wpl"
        if s.startswith("{"):
            return "plan"
        return "yaml"
    raise FormatError(f"{path}: unknown mission file type (use .yaml, .plan or .txt)")


def parse(text: str, fmt: str) -> mm.Mission:
    if fmt == "wpl":
        return parse_wpl(text)
    if fmt == "plan":
        return parse_plan(text)
    if fmt == "yaml":
        return parse_yaml(text)
    raise FormatError(f"unknown format {fmt!r}")


def format_as(mission: mm.Mission, fmt: str, origin: mm.Origin | None = None) -> str:
    if fmt == "wpl":
        return format_wpl(mission)
    if fmt == "plan":
        return format_plan(mission, origin)
    if fmt == "yaml":
        return format_yaml(mission)
    raise FormatError(f"unknown format {fmt!r}")


def load(path: Path | str) -> mm.Mission:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise FormatError(f"{p}: {e.strerror}") from None
    try:
        return parse(text, detect_format(p, text))
    except FormatError as e:
        raise FormatError(f"{p}: {e}") from None


def save(mission: mm.Mission, path: Path | str, fmt: str | None = None, origin: mm.Origin | None = None) -> None:
    p = Path(path)
    p.write_text(format_as(mission, fmt or detect_format(p), origin))
