"""``auv-mission plot``: a planned mission as a PNG: plan view (east right, north up, fence drawn, a
survey's polygon drawn) and depth profile along the path (depth down)."""

from __future__ import annotations

import math
from typing import Sequence

from mission import fence as geofence
from mission import model as mm


def path_points(mission: mm.Mission, origin: mm.Origin) -> list[geofence.NavPoint]:
    """The positions the mission goes to, in order (one pass: a DO_JUMP's repeats retrace it)."""
    return geofence.nav_points(mission, origin)


#: The survey polygon's colour (no other line of the plan view has it).
POLYGON_COLOR = "tab:purple"


def plot_mission(mission: mm.Mission, fence: mm.Mission, origin: mm.Origin, path: str, title: str = "",
                 polygon: Sequence[tuple[float, float]] = ()) -> None:
    """Write the mission's plan view and depth profile to ``path`` (PNG); ``polygon`` (north, east m):
    the survey area the operator gave (``auv-mission survey``), drawn under the path."""
    import matplotlib.pyplot as plt

    fig = mission_figure(mission, fence, origin, title, polygon)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mission_figure(mission: mm.Mission, fence: mm.Mission, origin: mm.Origin, title: str = "",
                   polygon: Sequence[tuple[float, float]] = ()):
    """The figure :func:`plot_mission` saves (plan view, depth profile)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = path_points(mission, origin)
    fig, (ax, prof) = plt.subplots(1, 2, figsize=(12, 5.5), gridspec_kw={"width_ratios": [3, 2]})
    draw_fence(ax, fence, origin)
    draw_polygon(ax, polygon)
    east = [0.0] + [p.east_m for p in pts]
    north = [0.0] + [p.north_m for p in pts]
    ax.plot(east, north, "-", color="tab:blue", lw=1.2, label="path")
    ax.plot(east[1:], north[1:], "o", color="tab:blue", ms=3)
    ax.plot([0.0], [0.0], "k^", ms=7, label="origin")
    for p in pts:
        if p.radius_m > 0:
            ax.add_patch(plt.Circle((p.east_m, p.north_m), p.radius_m, fill=False, ls=":", color="tab:blue"))
    for seq, it in enumerate(mission.items):
        if it.command != geofence.CMD_DO_JUMP:
            continue
        before = [p for p in pts if p.seq < seq]
        after = [p for p in pts if p.seq >= int(it.param1)]
        if before and after:  # the jump's leg, dashed
            a, b = before[-1], after[0]
            ax.plot([a.east_m, b.east_m], [a.north_m, b.north_m], "--", color="tab:orange", lw=1,
                    label=f"DO_JUMP to item {int(it.param1)}, {int(it.param2)} repeat(s)")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("plan view")
    dist = [0.0]
    for a, b in zip([(0.0, 0.0, 0.0)] + [p.ned for p in pts], [p.ned for p in pts]):
        dist.append(dist[-1] + math.dist(a, b))
    depth = [0.0] + [p.depth_m for p in pts]
    prof.plot(dist, depth, "-o", ms=3, color="tab:blue")
    prof.invert_yaxis()
    prof.set_xlabel("distance along the path [m]")
    prof.set_ylabel("depth [m]")
    prof.grid(True, alpha=0.3)
    prof.set_title("depth profile")
    fig.suptitle(title or "mission")
    fig.tight_layout()
    return fig


def draw_polygon(ax, polygon: Sequence[tuple[float, float]]) -> None:
    """A survey's polygon (north, east m) on a plan view (east right, north up), shaded; none: nothing."""
    if not polygon:
        return
    ring = list(polygon) + [polygon[0]]
    ax.fill([e for _, e in ring], [n for n, _ in ring], color=POLYGON_COLOR, alpha=0.12, lw=0)
    ax.plot([e for _, e in ring], [n for n, _ in ring], "-", color=POLYGON_COLOR, lw=1.5, label="survey polygon")


def draw_fence(ax, fence: mm.Mission, origin: mm.Origin) -> None:
    """The fence's zones on a plan view (east right, north up): inclusion green, exclusion red."""
    import matplotlib.pyplot as plt

    if not len(fence):
        return
    for zone in geofence.from_mission(fence, origin).zones:
        color = "tab:green" if zone.inclusion else "tab:red"
        label = "inclusion fence" if zone.inclusion else "exclusion fence"
        if zone.vertices:
            ne = list(zone.vertices) + [zone.vertices[0]]
            ax.plot([e for _, e in ne], [n for n, _ in ne], "-", color=color, lw=2, label=label)
        else:
            ax.add_patch(plt.Circle((zone.centre[1], zone.centre[0]), zone.radius_m, fill=False, color=color, lw=2,
                                    label=label))
