"""Mission model: MAVLink mission items, what they mean for this AUV, and their validation.

A :class:`Mission` is an ordered tuple of :class:`MissionItem` (MAVLink's mission item, in natural
units: x/y are degrees for global frames and metres for local frames, z is metres). The same model is
used by the vehicle (``autopilot.links.mavlink``), the upload tool and the file formats.

Positions are in ``MAV_FRAME_LOCAL_NED`` (x north, y east, z depth, metres from the configured
origin) or in a global frame (``GLOBAL``/``GLOBAL_INT``: altitude AMSL; ``GLOBAL_RELATIVE_ALT``/
``GLOBAL_RELATIVE_ALT_INT``: altitude relative to the origin, which is at the surface; depth =
-altitude). Depth must be within ``[0, depth_max]``. What this vehicle flies (anything else is
refused at upload, with the MAV_MISSION_RESULT a MAVLink client expects and a STATUSTEXT naming the
item, the field and the reason; :mod:`mission.executor` flies them):

* ``MAV_CMD_NAV_WAYPOINT`` (16): param1 hold time [s]: the vehicle cannot hover, so it holds by
  circling the point at reduced speed on a circle that fits inside the acceptance radius (radius =
  acceptance / :data:`HOLD_MARGIN`), or, where the acceptance radius is smaller than that, on the
  tightest circle it can fly (as ArduPlane holds at its own loiter radius; a STATUSTEXT says the
  circle is larger than the radius); 0 (the configured default) is widened to what can be held.
  param2 acceptance radius (0 = configured default): any radius is accepted. param3 pass radius: the vehicle passes beside the point at that
  distance (positive: the point on its right, as a clockwise orbit; negative: on its left).
  param4 yaw is ignored (the heading of an underactuated vehicle follows its path).
* ``MAV_CMD_NAV_LOITER_UNLIM`` (17), ``NAV_LOITER_TURNS`` (18, param1 turns),
  ``NAV_LOITER_TIME`` (19, param1 seconds, counted from when the vehicle is on the circle): circle
  the point, param3 radius (0 = configured loiter radius; positive clockwise, negative
  counter-clockwise seen from above, as MAVLink says), flown no faster than the circle allows; a
  radius below ``min_loiter_radius_m`` is refused (INVALID_PARAM3). The heading/exit params
  (param2, param4) are ignored. LOITER_UNLIM never completes: the operator moves the mission on.
* ``MAV_CMD_NAV_DELAY`` (93): param1 seconds (time-of-day delays, param1 = -1, are refused):
  circles where it is for that long.
* ``MAV_CMD_DO_JUMP`` (177): param1 target item, param2 repeat count (the jumps made: the items in
  between are flown 1 + repeat times; -1 = forever). The loop must hold a navigation item.
* ``MAV_CMD_DO_CHANGE_SPEED`` (178): param1 speed type 0 or 1, param2 speed in m/s in
  ``(0, speed_max]`` (-1 = no change, -2 = back to the default cruise speed); applies to the
  following items.
* ``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (20): to the rally point nearest the vehicle when rally points
  exist, else to the origin; at the surface.

Fence (``MAV_MISSION_TYPE_FENCE``) and rally (``MAV_MISSION_TYPE_RALLY``) lists are kept apart and
checked for their own commands (fence vertices/circles, rally points).

:func:`to_waypoints` gives the positions of the waypoints and returns (``auv-mission`` length and
plots); the vehicle flies the items with :mod:`mission.executor`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

# MAVLink numbers used here (from the common dialect; kept literal so the model needs no pymavlink).
MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6

GLOBAL_FRAMES = frozenset({MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_INT,
                           MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
AMSL_FRAMES = frozenset({MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT})
NAV_FRAMES = GLOBAL_FRAMES | {MAV_FRAME_LOCAL_NED}
DO_FRAMES = NAV_FRAMES | {MAV_FRAME_MISSION}

CMD_NAV_WAYPOINT = 16
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_LOITER_TURNS = 18
CMD_NAV_LOITER_TIME = 19
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_DELAY = 93
CMD_DO_JUMP = 177
CMD_DO_CHANGE_SPEED = 178
LOITER_COMMANDS = frozenset({CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TURNS, CMD_NAV_LOITER_TIME})
#: Items the vehicle navigates to or waits at (MISSION_ITEM_REACHED is sent for these).
NAV_COMMANDS = frozenset({CMD_NAV_WAYPOINT, CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_DELAY}) | LOITER_COMMANDS
#: A hold circles the point on a circle of acceptance radius / HOLD_MARGIN: the swing about the
#: circle (at most 20 % of its radius once settled, the guidance's bound) stays inside the radius.
HOLD_MARGIN = 1.25
MAX_WAIT_S = 86400.0      #: longest hold, loiter time or delay accepted [s]
MAX_TURNS = 1000.0        #: most loiter turns accepted
MAX_REPEAT = 10000        #: highest DO_JUMP repeat count accepted (-1 = forever)
CMD_NAV_FENCE_RETURN_POINT = 5000
CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
CMD_NAV_FENCE_CIRCLE_INCLUSION = 5003
CMD_NAV_FENCE_CIRCLE_EXCLUSION = 5004
CMD_NAV_RALLY_POINT = 5100

MISSION_TYPE_MISSION = 0
MISSION_TYPE_FENCE = 1
MISSION_TYPE_RALLY = 2
MISSION_TYPE_ALL = 255
MISSION_TYPES = (MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY)
MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally"}

# MAV_MISSION_RESULT
ACCEPTED = 0
ERROR = 1
UNSUPPORTED_FRAME = 2
UNSUPPORTED = 3
NO_SPACE = 4
INVALID = 5
INVALID_PARAM1 = 6
INVALID_PARAM2 = 7
INVALID_PARAM3 = 8
INVALID_PARAM4 = 9
INVALID_PARAM5_X = 10
INVALID_PARAM6_Y = 11
INVALID_PARAM7 = 12
INVALID_SEQUENCE = 13
DENIED = 14
OPERATION_CANCELLED = 15

RESULT_NAMES = {
    0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
    6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
    14: "DENIED", 15: "OPERATION_CANCELLED",
}

EARTH_RADIUS_M = 6378137.0


def f32(x: float) -> float:
    """Round to the nearest float32 (what a MAVLink float field carries); NaN stays NaN."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def same_float(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@dataclass(frozen=True)
class Origin:
    """The mission origin: local NED (0, 0, 0) is here, at the surface (altitude ``alt_m`` AMSL)."""

    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0

    def to_ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north, east) metres of a lat/lon from the origin (local tangent plane, equirectangular)."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        dlon = (lon_deg - self.lon_deg + 180.0) % 360.0 - 180.0
        east = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return north, east

    def to_latlon(self, north_m: float, east_m: float) -> tuple[float, float]:
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        c = math.cos(math.radians(self.lat_deg))
        lon = self.lon_deg + (math.degrees(east_m / (EARTH_RADIUS_M * c)) if c > 1e-9 else 0.0)
        lon = (lon + 180.0) % 360.0 - 180.0
        return lat, lon


@dataclass(frozen=True)
class MissionLimits:
    """What the vehicle accepts. ``depth_max_m`` from LIM_DEPTH_MAX, ``max_items`` from the config."""

    depth_max_m: float = 100.0
    max_items: int = 1000
    speed_max_mps: float = 2.5
    range_max_m: float = 20000.0
    acceptance_max_m: float = 100.0
    origin: Origin = field(default_factory=Origin)
    default_acceptance_m: float = 4.0  #: GUI_ACC_RAD: what an acceptance radius of 0 means
    #: the tightest circle the vehicle can loiter on (at its lowest speed) [m]
    min_loiter_radius_m: float = 4.2
    loiter_radius_max_m: float = 1000.0

    @property
    def min_hold_acceptance_m(self) -> float:
        """The smallest acceptance radius a waypoint with a hold time can have [m]."""
        return HOLD_MARGIN * self.min_loiter_radius_m


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item, natural units (x/y degrees in global frames, metres in local ones).

    ``current`` is not kept: the vehicle's current item is a vehicle state, not part of the mission.
    """

    command: int
    frame: int = MAV_FRAME_LOCAL_NED
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    autocontinue: bool = True
    mission_type: int = MISSION_TYPE_MISSION

    # -- wire encoding ---------------------------------------------------------------------------
    def x_int(self) -> int:
        return _to_int(self.x, self.frame)

    def y_int(self) -> int:
        return _to_int(self.y, self.frame)

    @classmethod
    def from_int(cls, command: int, frame: int, params: Sequence[float], x: int, y: int, z: float,
                 autocontinue: bool = True, mission_type: int = 0) -> "MissionItem":
        """From MISSION_ITEM_INT fields (x/y scaled integers)."""
        s = 1e7 if frame in GLOBAL_FRAMES else 1e4
        p = [float(v) for v in params]
        return cls(int(command), int(frame), p[0], p[1], p[2], p[3], x / s, y / s, float(z),
                   bool(autocontinue), int(mission_type))

    def normalized(self) -> "MissionItem":
        """The item as it comes back from a MAVLink round trip (float32 params, scaled-int x/y)."""
        s = 1e7 if self.frame in GLOBAL_FRAMES else 1e4
        return replace(self, param1=f32(self.param1), param2=f32(self.param2), param3=f32(self.param3),
                       param4=f32(self.param4), x=self.x_int() / s, y=self.y_int() / s, z=f32(self.z),
                       autocontinue=bool(self.autocontinue))

    def same(self, other: "MissionItem") -> bool:
        """Field-by-field equality with NaN == NaN."""
        return (self.command == other.command and self.frame == other.frame
                and self.autocontinue == other.autocontinue and self.mission_type == other.mission_type
                and all(same_float(a, b) for a, b in zip(self._floats(), other._floats())))

    def _floats(self) -> tuple[float, ...]:
        return (self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z)

    def to_json(self) -> dict:
        return {"command": self.command, "frame": self.frame,
                "params": [_jf(v) for v in (self.param1, self.param2, self.param3, self.param4)],
                "x": self.x, "y": self.y, "z": self.z, "autocontinue": self.autocontinue,
                "mission_type": self.mission_type}

    @classmethod
    def from_json(cls, d: dict) -> "MissionItem":
        p = [_fj(v) for v in d["params"]]
        return cls(int(d["command"]), int(d["frame"]), p[0], p[1], p[2], p[3], float(d["x"]), float(d["y"]),
                   float(d["z"]), bool(d.get("autocontinue", True)), int(d.get("mission_type", 0)))


def _jf(v: float):
    return None if math.isnan(v) else v


def _fj(v) -> float:
    return math.nan if v is None else float(v)


def _to_int(v: float, frame: int) -> int:
    if not math.isfinite(v):
        return 0
    s = 1e7 if frame in GLOBAL_FRAMES else 1e4
    r = int(round(v * s))
    return max(-(2**31), min(2**31 - 1, r))


@dataclass(frozen=True)
class Mission:
    """An ordered list of mission items of one mission type."""

    items: tuple[MissionItem, ...] = ()
    mission_type: int = MISSION_TYPE_MISSION

    def __post_init__(self):
        object.__setattr__(self, "items", tuple(self.items))

    def __len__(self) -> int:
        return len(self.items)

    def normalized(self) -> "Mission":
        return Mission(tuple(i.normalized() for i in self.items), self.mission_type)

    def same(self, other: "Mission") -> bool:
        return (len(self.items) == len(other.items) and self.mission_type == other.mission_type
                and all(a.same(b) for a, b in zip(self.items, other.items)))

    def to_json(self) -> dict:
        return {"format": "auv-mission-store/1", "mission_type": self.mission_type,
                "items": [i.to_json() for i in self.items]}

    @classmethod
    def from_json(cls, d: dict) -> "Mission":
        mt = int(d.get("mission_type", 0))
        return cls(tuple(MissionItem.from_json(i) for i in d["items"]), mt)


@dataclass(frozen=True)
class Waypoint:
    """What guidance consumes: a point to reach (local NED from the origin), how close, how fast."""

    north_m: float
    east_m: float
    depth_m: float
    acceptance_radius_m: float
    speed_mps: float
    seq: int


class ValidationError(ValueError):
    """An item the vehicle refuses; ``result`` is the MAV_MISSION_RESULT, ``seq`` the item index."""

    def __init__(self, result: int, message: str, seq: int | None = None):
        super().__init__(message)
        self.result = result
        self.seq = seq

    def __str__(self) -> str:
        base = super().__str__()
        where = f"item {self.seq}: " if self.seq is not None else ""
        return f"{where}{base} ({RESULT_NAMES.get(self.result, self.result)})"


def item_depth(item: MissionItem, origin: Origin) -> float:
    if item.frame == MAV_FRAME_LOCAL_NED:
        return item.z
    if item.frame in AMSL_FRAMES:
        return origin.alt_m - item.z
    return -item.z


def item_ne(item: MissionItem, origin: Origin) -> tuple[float, float]:
    if item.frame == MAV_FRAME_LOCAL_NED:
        return item.x, item.y
    return origin.to_ne(item.x, item.y)


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def validate_item(item: MissionItem, limits: MissionLimits, seq: int | None = None) -> None:
    """Raise :class:`ValidationError` if the vehicle cannot fly ``item``."""

    def bad(result: int, msg: str):
        raise ValidationError(result, msg, seq)

    mt = item.mission_type
    if mt not in MISSION_TYPES:
        bad(UNSUPPORTED, f"mission type {mt} not supported")
    cmd, fr = item.command, item.frame
    if mt == MISSION_TYPE_MISSION:
        check = _MISSION_CHECKS.get(cmd)
        if check is None:
            bad(UNSUPPORTED, f"command {cmd} not supported in a mission")
        check(item, limits, bad)
    elif mt == MISSION_TYPE_FENCE:
        if cmd in (CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            if not _finite(item.param1) or item.param1 < 3 or item.param1 != int(item.param1):
                bad(INVALID_PARAM1, f"polygon vertex count {item.param1} invalid")
        elif cmd in (CMD_NAV_FENCE_CIRCLE_INCLUSION, CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            if not _finite(item.param1) or item.param1 <= 0:
                bad(INVALID_PARAM1, f"circle radius {item.param1} invalid")
        elif cmd != CMD_NAV_FENCE_RETURN_POINT:
            bad(UNSUPPORTED, f"command {cmd} not a fence item")
        if fr not in NAV_FRAMES:
            bad(UNSUPPORTED_FRAME, f"frame {fr} not supported for a fence item")
        _check_xy(item, limits, bad)
    else:
        if cmd != CMD_NAV_RALLY_POINT:
            bad(UNSUPPORTED, f"command {cmd} not a rally item")
        if fr not in NAV_FRAMES:
            bad(UNSUPPORTED_FRAME, f"frame {fr} not supported for a rally point")
        _check_position(item, limits, bad)


def _frame(item: MissionItem, frames, name: str, bad) -> None:
    if item.frame not in frames:
        bad(UNSUPPORTED_FRAME, f"frame {item.frame} not supported for {name}")


def _wait(v: float, result: int, what: str, bad) -> None:
    if not _finite(v) or not 0 <= v <= MAX_WAIT_S:
        bad(result, f"{what} {v:g} s not in 0..{MAX_WAIT_S:g}")


def _check_waypoint(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, NAV_FRAMES, "NAV_WAYPOINT", bad)
    _wait(item.param1, INVALID_PARAM1, "param1 hold time", bad)
    acc = item.param2
    if not _finite(acc) or acc < 0 or acc > limits.acceptance_max_m:
        bad(INVALID_PARAM2, f"param2 acceptance radius {acc} outside [0, {limits.acceptance_max_m}] m")
    if not (_finite(item.param3) or math.isnan(item.param3)) or abs(item.param3) > limits.acceptance_max_m:
        bad(INVALID_PARAM3, f"param3 pass radius {item.param3} outside +-{limits.acceptance_max_m:g} m")
    if math.isinf(item.param4):
        bad(INVALID_PARAM4, "param4 yaw must be finite or NaN")
    _check_position(item, limits, bad)


def _check_loiter(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, NAV_FRAMES, "a loiter", bad)
    if item.command == CMD_NAV_LOITER_TURNS:
        t = item.param1
        if not _finite(t) or not 0 < t <= MAX_TURNS:
            bad(INVALID_PARAM1, f"param1 turns {t:g} not in (0, {MAX_TURNS:g}]")
    elif item.command == CMD_NAV_LOITER_TIME:
        _wait(item.param1, INVALID_PARAM1, "param1 loiter time", bad)
    r = 0.0 if math.isnan(item.param3) else item.param3
    if not _finite(r) or (r != 0 and not limits.min_loiter_radius_m - 1e-6 <= abs(r) <= limits.loiter_radius_max_m):
        bad(INVALID_PARAM3, f"param3 radius {r:g} m not in "
                            f"{limits.min_loiter_radius_m:.1f}..{limits.loiter_radius_max_m:g} m")
    _check_position(item, limits, bad)


def _check_delay(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, DO_FRAMES, "NAV_DELAY", bad)
    if item.param1 == -1:
        bad(INVALID_PARAM1, "param1 -1: time-of-day delay unsupported")
    _wait(item.param1, INVALID_PARAM1, "param1 delay", bad)


def _check_jump(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, DO_FRAMES, "DO_JUMP", bad)
    t, n = item.param1, item.param2
    if not _finite(t) or t < 0 or t != int(t):
        bad(INVALID_PARAM1, f"param1 jump target {t} not an item")
    if not _finite(n) or n != int(n) or not -1 <= n <= MAX_REPEAT:
        bad(INVALID_PARAM2, f"param2 repeat count {n} not in -1..{MAX_REPEAT}")


def _check_speed(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, DO_FRAMES, "DO_CHANGE_SPEED", bad)
    if item.param1 not in (0.0, 1.0):
        bad(INVALID_PARAM1, f"param1 speed type {item.param1} not supported (0 or 1)")
    sp = item.param2
    if not _finite(sp) or not (sp in (-1.0, -2.0) or 0 < sp <= limits.speed_max_mps + 1e-6):
        bad(INVALID_PARAM2, f"param2 speed {sp} m/s outside (0, {limits.speed_max_mps}]")
    if not (math.isnan(item.param4) or item.param4 == 0):
        bad(INVALID_PARAM4, "param4: relative speed change not supported")


def _check_rtl(item: MissionItem, limits: MissionLimits, bad) -> None:
    _frame(item, DO_FRAMES, "NAV_RETURN_TO_LAUNCH", bad)


_MISSION_CHECKS = {
    CMD_NAV_WAYPOINT: _check_waypoint, CMD_NAV_LOITER_UNLIM: _check_loiter, CMD_NAV_LOITER_TURNS: _check_loiter,
    CMD_NAV_LOITER_TIME: _check_loiter, CMD_NAV_DELAY: _check_delay, CMD_DO_JUMP: _check_jump,
    CMD_DO_CHANGE_SPEED: _check_speed, CMD_NAV_RETURN_TO_LAUNCH: _check_rtl,
}


def check_jumps(mission: Mission) -> None:
    """Raise :class:`ValidationError` for a DO_JUMP whose target is not in the list, is itself, or
    whose loop holds no navigation item (it would spin without the vehicle moving)."""
    items = mission.items
    for seq, it in enumerate(items):
        if it.command != CMD_DO_JUMP or mission.mission_type != MISSION_TYPE_MISSION or not _finite(it.param1):
            continue  # (a non-finite target is the item check's to refuse)
        t = int(it.param1)
        if not 0 <= t < len(items) or t == seq:
            raise ValidationError(INVALID_PARAM1, f"param1 jump target {t}: no such other item", seq)
        lo, hi = (t, seq) if t < seq else (seq, t)
        if t < seq and not any(items[i].command in NAV_COMMANDS for i in range(lo, hi)):
            raise ValidationError(INVALID_PARAM1, f"param1 loop to {t} has no navigation item", seq)


def _check_xy(item: MissionItem, limits: MissionLimits, bad) -> None:
    if item.frame in GLOBAL_FRAMES:
        if not _finite(item.x) or not -90.0 <= item.x <= 90.0:
            bad(INVALID_PARAM5_X, f"latitude {item.x} invalid")
        if not _finite(item.y) or not -180.0 <= item.y <= 180.0:
            bad(INVALID_PARAM6_Y, f"longitude {item.y} invalid")
    else:
        if not _finite(item.x):
            bad(INVALID_PARAM5_X, "x not finite")
        if not _finite(item.y):
            bad(INVALID_PARAM6_Y, "y not finite")
    n, e = item_ne(item, limits.origin)
    if math.hypot(n, e) > limits.range_max_m:
        bad(INVALID_PARAM5_X, f"{math.hypot(n, e):.0f} m from the origin, more than {limits.range_max_m:g} m")


def _check_position(item: MissionItem, limits: MissionLimits, bad) -> None:
    _check_xy(item, limits, bad)
    if not _finite(item.z):
        bad(INVALID_PARAM7, "altitude/depth not finite")
    d = item_depth(item, limits.origin)
    if d < -1e-3:
        bad(INVALID_PARAM7, f"depth {d:g} m is above the surface")
    if d > limits.depth_max_m + 1e-6:
        bad(INVALID_PARAM7, f"depth {d:g} m below the limit {limits.depth_max_m:g} m")


def validate_mission(mission: Mission, limits: MissionLimits) -> None:
    """Raise :class:`ValidationError` for the first problem: count, then each item."""
    if len(mission.items) > limits.max_items:
        raise ValidationError(NO_SPACE, f"{len(mission.items)} items, the vehicle takes at most {limits.max_items}")
    for seq, item in enumerate(mission.items):
        if item.mission_type != mission.mission_type:
            raise ValidationError(INVALID, f"mission type {item.mission_type} in a {mission.mission_type} list", seq)
        validate_item(item, limits, seq)
    check_jumps(mission)


def mission_problems(mission: Mission, limits: MissionLimits) -> list[str]:
    """All problems, one line each (empty list: the vehicle would accept the mission)."""
    out = []
    if len(mission.items) > limits.max_items:
        out.append(f"{len(mission.items)} items, the vehicle takes at most {limits.max_items} (NO_SPACE)")
    for seq, item in enumerate(mission.items):
        try:
            validate_item(item, limits, seq)
        except ValidationError as e:
            out.append(str(e))
    try:
        check_jumps(mission)
    except ValidationError as e:
        out.append(str(e))
    return out


def to_waypoints(mission: Mission, origin: Origin, cruise_speed_mps: float,
                 default_acceptance_m: float) -> tuple[Waypoint, ...]:
    """The points of the navigation items, in list order (jumps not followed; for a mission's length
    and plots: the vehicle flies the items with :mod:`mission.executor`). The mission must have been
    validated.

    DO_CHANGE_SPEED sets the speed of the following waypoints (-2: back to ``cruise_speed_mps``);
    an acceptance radius of 0 means ``default_acceptance_m``; a loiter is its centre;
    NAV_RETURN_TO_LAUNCH is a waypoint at the origin, at the surface.
    """
    speed = cruise_speed_mps
    out: list[Waypoint] = []
    for seq, it in enumerate(mission.items):
        if it.command == CMD_DO_CHANGE_SPEED:
            if it.param2 == -2.0:
                speed = cruise_speed_mps
            elif it.param2 > 0:
                speed = float(it.param2)
        elif it.command == CMD_NAV_WAYPOINT or it.command in LOITER_COMMANDS:
            n, e = item_ne(it, origin)
            r = float(it.param2) if it.command == CMD_NAV_WAYPOINT and it.param2 > 0 else default_acceptance_m
            out.append(Waypoint(n, e, max(0.0, item_depth(it, origin)), r, speed, seq))
        elif it.command == CMD_NAV_RETURN_TO_LAUNCH:
            out.append(Waypoint(0.0, 0.0, 0.0, default_acceptance_m, speed, seq))
    return tuple(out)


def waypoint(north: float, east: float, depth: float, radius: float = 0.0) -> MissionItem:
    """A NAV_WAYPOINT in MAV_FRAME_LOCAL_NED (convenience)."""
    return MissionItem(CMD_NAV_WAYPOINT, MAV_FRAME_LOCAL_NED, 0.0, radius, 0.0, math.nan, north, east, depth)


def change_speed(speed: float) -> MissionItem:
    return MissionItem(CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, 1.0, speed, -1.0, 0.0, 0.0, 0.0, 0.0)


def return_to_launch() -> MissionItem:
    return MissionItem(CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION)


def mission_of(items: Iterable[MissionItem], mission_type: int = MISSION_TYPE_MISSION) -> Mission:
    return Mission(tuple(replace(i, mission_type=mission_type) for i in items), mission_type)
