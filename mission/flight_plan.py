"""The flight a mission plans, item by item as :mod:`mission.executor` flies it, jumps followed. Pure.

What it gives: the points in the order they are flown (a DO_JUMP repeats its items: the path
returns to the jump's target), the path length along them, and the planned time: each leg at the
speed DO_CHANGE_SPEED set for it, each hold, delay and loiter time, each loiter turn at the speed
its circle allows. ``auv-mission validate`` and ``survey`` print its length; ``auv-sim`` limits a
mission run by its time plus :data:`TIME_MARGIN` (a mission that never ends, an unlimited loiter
or a jump repeated forever, has an infinite planned time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

from mission import model as mm

#: A run is limited to the planned time times this, plus :data:`TIME_MARGIN_S`: the start from rest,
#: the slowing down for turns and holds, the way onto loiter circles (the box flies in 1.16x its
#: planned time, a 2-pass survey in 1.17x, measured).
TIME_MARGIN = 1.5
TIME_MARGIN_S = 60.0
#: At most this many items are stepped through (a jump within a jump multiplies them).
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class PlannedFlight:
    points: tuple[tuple[float, float, float, float], ...]  #: (north, east, depth, acceptance) [m], start first
    length_m: float  #: along the points, jumps followed [m]
    time_s: float  #: planned time [s] (inf: the mission does not end by itself)

    def run_limit_s(self) -> float:
        """How long a simulation of the mission may run [s] before it counts as not finished."""
        return self.time_s * TIME_MARGIN + TIME_MARGIN_S


def planned_flight(mission: mm.Mission, start: Sequence[float] = (0.0, 0.0, 0.0), origin: mm.Origin | None = None,
                   cruise_speed_mps: float = 1.5, default_acceptance_m: float = 4.0, loiter_radius_m: float = 15.0,
                   loiter_speed_mps: Callable[[float], float] | None = None) -> PlannedFlight:
    """The flight of a validated ``mission`` from ``start`` (north, east, depth) [m].

    ``loiter_speed_mps(radius)`` is the speed a loiter circle allows (None: the speed command)."""
    origin = origin or mm.Origin()
    items = mission.items
    pts = [(*(float(v) for v in start[:3]), 0.0)]
    speed, length, time_s = cruise_speed_mps, 0.0, 0.0
    jumps: dict[int, int] = {}
    i = steps = 0
    while i < len(items) and steps < MAX_STEPS:
        it, steps = items[i], steps + 1
        c = it.command
        if c == mm.CMD_DO_CHANGE_SPEED:
            speed = cruise_speed_mps if it.param2 == -2.0 else (it.param2 if it.param2 > 0 else speed)
        elif c == mm.CMD_DO_JUMP:
            done = jumps.get(i, 0)
            if it.param2 < 0:
                time_s = math.inf
            elif done < it.param2:
                jumps[i] = done + 1
                i = int(it.param1)
                continue
        elif c == mm.CMD_NAV_DELAY:
            time_s += max(0.0, it.param1)
        elif c in mm.NAV_COMMANDS:
            p = _point(it, origin, default_acceptance_m)
            leg = math.dist(pts[-1][:3], p[:3])
            pts.append(p)
            length += leg
            time_s += leg / max(speed, 1e-3) + _dwell_s(it, speed, loiter_radius_m, loiter_speed_mps)
        i += 1
    return PlannedFlight(tuple(pts), length, time_s)


def _point(it: mm.MissionItem, origin: mm.Origin, default_acceptance_m: float) -> tuple[float, float, float, float]:
    if it.command == mm.CMD_NAV_RETURN_TO_LAUNCH:
        return (0.0, 0.0, 0.0, default_acceptance_m)
    n, e = mm.item_ne(it, origin)
    acc = it.param2 if it.command == mm.CMD_NAV_WAYPOINT and it.param2 > 0 else default_acceptance_m
    return (n, e, max(0.0, mm.item_depth(it, origin)), float(acc))


def _dwell_s(it: mm.MissionItem, speed: float, loiter_radius_m: float,
             loiter_speed_mps: Callable[[float], float] | None) -> float:
    """Time [s] spent at a navigation item beyond the leg to it."""
    c = it.command
    if c == mm.CMD_NAV_WAYPOINT:
        return max(0.0, it.param1)
    if c == mm.CMD_NAV_LOITER_UNLIM:
        return math.inf
    if c == mm.CMD_NAV_LOITER_TIME:
        return max(0.0, it.param1)
    if c == mm.CMD_NAV_LOITER_TURNS:
        r = abs(it.param3) if math.isfinite(it.param3) and it.param3 != 0 else loiter_radius_m
        v = min(speed, loiter_speed_mps(r)) if loiter_speed_mps is not None else speed
        return max(0.0, it.param1) * 2.0 * math.pi * r / max(v, 1e-3)
    return 0.0
