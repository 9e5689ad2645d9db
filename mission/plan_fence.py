"""QGroundControl ``.plan`` ``geoFence`` and ``rallyPoints`` sections <-> fence and rally mission lists.

The sections, as QGroundControl writes them (positions ``[lat, lon]`` degrees, radius metres)::

    "geoFence": {"version": 2,
                 "circles":  [{"version": 1, "inclusion": true, "circle": {"center": [lat, lon], "radius": 50}}],
                 "polygons": [{"version": 1, "inclusion": true, "polygon": [[lat, lon], ...]}],
                 "breachReturn": [lat, lon, alt]}          # optional
    "rallyPoints": {"version": 2, "points": [[lat, lon, alt], ...]}

A polygon becomes its vertices as FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION items (param1 = vertex
count), a circle a FENCE_CIRCLE_INCLUSION/EXCLUSION item (param1 = radius), the breach return point
a FENCE_RETURN_POINT, all in ``MAV_FRAME_GLOBAL`` as QGroundControl sends them; polygons come first,
then circles, then the return point. A rally point is a NAV_RALLY_POINT in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (altitude relative to the surface origin: depth = -alt).
Fence or rally items in a local frame are written as lat/lon from the plan's home position.
``parse_sections(format_sections(f, r))`` gives the same lists back for global-frame items.
"""

from __future__ import annotations

import json
import math
from typing import Any

from mission import formats
from mission import model as mm

FENCE_FRAME = mm.MAV_FRAME_GLOBAL
RALLY_FRAME = mm.MAV_FRAME_GLOBAL_RELATIVE_ALT


# --------------------------------------------------------------------------------- .plan -> lists
def parse_sections(text: str) -> tuple[mm.Mission, mm.Mission]:
    """(fence, rally) lists of a .plan file (empty when a section is absent)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise formats.FormatError(f"not JSON: {e}") from None
    if not isinstance(doc, dict):
        raise formats.FormatError("not a QGroundControl plan")
    return _fence(doc.get("geoFence") or {}), _rally(doc.get("rallyPoints") or {})


def _fence(sec: Any) -> mm.Mission:
    if not isinstance(sec, dict):
        raise formats.FormatError("geoFence: expected an object")
    items: list[mm.MissionItem] = []
    for n, poly in enumerate(sec.get("polygons") or []):
        where = f"geoFence.polygons[{n}]"
        verts = _list(poly, "polygon", where)
        if len(verts) < 3:
            raise formats.FormatError(f"{where}: a polygon needs at least 3 vertices, got {len(verts)}")
        cmd = (mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if _inclusion(poly, where)
               else mm.CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for k, v in enumerate(verts):
            lat, lon = _latlon(v, f"{where}.polygon[{k}]")
            items.append(mm.MissionItem(cmd, FENCE_FRAME, float(len(verts)), 0.0, 0.0, 0.0, lat, lon, 0.0,
                                        mission_type=mm.MISSION_TYPE_FENCE))
    for n, circ in enumerate(sec.get("circles") or []):
        where = f"geoFence.circles[{n}]"
        c = circ.get("circle") if isinstance(circ, dict) else None
        if not isinstance(c, dict):
            raise formats.FormatError(f"{where}: missing 'circle'")
        lat, lon = _latlon(c.get("center"), f"{where}.circle.center")
        radius = _number(c.get("radius"), f"{where}.circle.radius")
        cmd = mm.CMD_NAV_FENCE_CIRCLE_INCLUSION if _inclusion(circ, where) else mm.CMD_NAV_FENCE_CIRCLE_EXCLUSION
        items.append(mm.MissionItem(cmd, FENCE_FRAME, radius, 0.0, 0.0, 0.0, lat, lon, 0.0,
                                    mission_type=mm.MISSION_TYPE_FENCE))
    ret = sec.get("breachReturn")
    if isinstance(ret, list) and len(ret) >= 2 and all(isinstance(v, (int, float)) for v in ret[:2]) \
            and not any(math.isnan(v) for v in ret[:2]):
        alt = float(ret[2]) if len(ret) > 2 and isinstance(ret[2], (int, float)) else 0.0
        items.append(mm.MissionItem(mm.CMD_NAV_FENCE_RETURN_POINT, FENCE_FRAME, 0.0, 0.0, 0.0, 0.0,
                                    float(ret[0]), float(ret[1]), alt, mission_type=mm.MISSION_TYPE_FENCE))
    return mm.Mission(tuple(items), mm.MISSION_TYPE_FENCE)


def _rally(sec: Any) -> mm.Mission:
    if not isinstance(sec, dict):
        raise formats.FormatError("rallyPoints: expected an object")
    items = []
    for n, p in enumerate(sec.get("points") or []):
        where = f"rallyPoints.points[{n}]"
        if not isinstance(p, list) or len(p) != 3:
            raise formats.FormatError(f"{where}: expected [lat, lon, alt]")
        lat, lon = _latlon(p[:2], where)
        items.append(mm.MissionItem(mm.CMD_NAV_RALLY_POINT, RALLY_FRAME, 0.0, 0.0, 0.0, 0.0, lat, lon,
                                    _number(p[2], f"{where} alt"), mission_type=mm.MISSION_TYPE_RALLY))
    return mm.Mission(tuple(items), mm.MISSION_TYPE_RALLY)


def _inclusion(d: Any, where: str) -> bool:
    v = d.get("inclusion", True) if isinstance(d, dict) else None
    if not isinstance(v, bool):
        raise formats.FormatError(f"{where}: 'inclusion' must be true or false")
    return v


def _list(d: Any, key: str, where: str) -> list:
    v = d.get(key) if isinstance(d, dict) else None
    if not isinstance(v, list):
        raise formats.FormatError(f"{where}: missing '{key}' list")
    return v


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise formats.FormatError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def _latlon(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) < 2:
        raise formats.FormatError(f"{where}: expected [lat, lon]")
    return _number(v[0], f"{where} lat"), _number(v[1], f"{where} lon")


# --------------------------------------------------------------------------------- lists -> .plan
def format_sections(fence: mm.Mission, rally: mm.Mission, origin: mm.Origin) -> dict:
    """``{"geoFence": ..., "rallyPoints": ...}`` of the lists; :class:`~mission.model.ValidationError`
    for a polygon whose vertices are not consecutive."""
    polygons, circles, ret = [], [], None
    items = fence.items
    seq = 0
    while seq < len(items):
        it = items[seq]
        if it.command in (mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mm.CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = int(it.param1)
            verts = items[seq:seq + n]
            if len(verts) != n or any(v.command != it.command for v in verts):
                raise mm.ValidationError(mm.INVALID, f"polygon of {n} vertices broken", seq)
            polygons.append({"version": 1, "inclusion": it.command == mm.CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             "polygon": [list(_global(v, origin)) for v in verts]})
            seq += n
            continue
        if it.command in (mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, mm.CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            circles.append({"version": 1, "inclusion": it.command == mm.CMD_NAV_FENCE_CIRCLE_INCLUSION,
                            "circle": {"center": list(_global(it, origin)), "radius": it.param1}})
        elif it.command == mm.CMD_NAV_FENCE_RETURN_POINT:
            ret = [*_global(it, origin), it.z]
        seq += 1
    geo: dict[str, Any] = {"version": 2, "circles": circles, "polygons": polygons}
    if ret is not None:
        geo["breachReturn"] = ret
    points = [[*_global(it, origin), -mm.item_depth(it, origin)] for it in rally.items]
    return {"geoFence": geo, "rallyPoints": {"version": 2, "points": points}}


def _global(it: mm.MissionItem, origin: mm.Origin) -> tuple[float, float]:
    if it.frame in mm.GLOBAL_FRAMES:
        return it.x, it.y
    return origin.to_latlon(it.x, it.y)


def format_plan(mission: mm.Mission, fence: mm.Mission, rally: mm.Mission, origin: mm.Origin | None = None) -> str:
    """A whole .plan: the mission (:func:`mission.formats.format_plan`) and both sections."""
    o = origin or mm.Origin()
    doc = json.loads(formats.format_plan(mission, o))
    doc.update(format_sections(fence, rally, o))
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


# --------------------------------------------------------------------------------- files
def load_all(path) -> tuple[mm.Mission, mm.Mission, mm.Mission]:
    """(mission, fence, rally) of a mission file; WPL and YAML files hold no fence or rally."""
    from pathlib import Path

    p = Path(path)
    mission = formats.load(p)
    text = p.read_text()
    if formats.detect_format(p, text) != "plan":
        return mission, mm.Mission((), mm.MISSION_TYPE_FENCE), mm.Mission((), mm.MISSION_TYPE_RALLY)
    try:
        fence, rally = parse_sections(text)
    except formats.FormatError as e:
        raise formats.FormatError(f"{p}: {e}") from None
    return mission, fence, rally
