"""PNG plots of a run, in the manner of the paper's Figs. 2-11 (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from autopilot.core.controller import PITCH_PARAMS, SURGE_PARAMS, YAW_PARAMS
from autopilot.core.virtual_controls import wrap_angle


#: The reference is drawn over the vehicle, thinner and dashed, so both show where they coincide.
VEHICLE_STYLE = {"color": "tab:blue", "lw": 2.4, "label": "vehicle", "zorder": 2}
REFERENCE_STYLE = {"color": "tab:red", "lw": 1.0, "ls": (0, (4, 3)), "label": "reference", "zorder": 3}
PLAN_STYLE = {"color": "0.35", "lw": 1.0, "label": "planned path", "zorder": 1}


def write_plots(t, states, refs, taus, ratios, out_dir: str | Path, title: str = "", applied=None,
                plan: Sequence[Sequence[float]] | None = None, fence=None, polygon=()) -> list[Path]:
    """Write trajectory_3d, trajectory_plan, position_errors, angle_errors, torques, estimates PNGs.

    ``states``/``refs`` are sequences of 10-state tuples (SI), ``taus`` of (tau_u, tau_q, tau_r) the
    controller demanded, ``applied`` what the actuators produced (None: not known), ``ratios`` of the
    22 estimate ratios per step (may be empty), ``plan`` a mission's planned path as (north, east,
    depth, acceptance radius) [m], from the start (radius 0) on: drawn with its waypoints and their
    acceptance circles; ``fence`` a (fence list, origin) and ``polygon`` a survey's area (north, east)
    [m] drawn on the plan view. Returns the paths written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(out_dir)
    col = lambda rows, i: [row[i] for row in rows]  # noqa: E731
    paths = []

    def save(fig, name):
        fig.suptitle(f"{title}: {name.replace('_', ' ')}" if title else name)
        fig.tight_layout()
        p = out / f"{name}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if plan:
        ax.plot(col(plan, 1), col(plan, 0), col(plan, 2), **PLAN_STYLE)
        ax.plot(col(plan, 1)[1:], col(plan, 0)[1:], col(plan, 2)[1:], "ko", ms=4, label="waypoints")
    ax.plot(col(states, 1), col(states, 0), col(states, 2), **VEHICLE_STYLE)
    ax.plot(col(refs, 1), col(refs, 0), col(refs, 2), **REFERENCE_STYLE)
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_zlabel("z depth [m]")
    ax.invert_zaxis()
    ax.legend()
    save(fig, "trajectory_3d")

    fig, ax = plt.subplots(figsize=(7, 6))
    if plan:
        _draw_plan(ax, plan, plt)
    from mission.plot import draw_fence, draw_polygon

    draw_polygon(ax, polygon)
    if fence is not None:
        draw_fence(ax, *fence)
    ax.plot(col(states, 1), col(states, 0), **VEHICLE_STYLE)
    ax.plot(col(refs, 1), col(refs, 0), **REFERENCE_STYLE)
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "trajectory_plan")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, i, name in zip(axes, range(3), ("x - xd", "y - yd", "z - zd")):
        ax.plot(t, [s[i] - r[i] for s, r in zip(states, refs)])
        ax.set_ylabel(f"{name} [m]")
        ax.grid(True)
    axes[-1].set_xlabel("t [s]")
    save(fig, "position_errors")

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axes[0].plot(t, [s[3] - r[3] for s, r in zip(states, refs)])
    axes[0].set_ylabel("theta - thd [rad]")
    axes[1].plot(t, [wrap_angle(s[4] - r[4]) for s, r in zip(states, refs)])
    axes[1].set_ylabel("psi - psd [rad]")
    for ax, name in zip(axes, ("theta - thd", "psi - psd")):
        ax.grid(True)
        ax.secondary_yaxis("right", functions=(np.degrees, np.radians)).set_ylabel(f"{name} [deg]")
    axes[-1].set_xlabel("t [s]")
    save(fig, "angle_errors")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, i, name in zip(axes, range(3), ("tau_u [N]", "tau_q [N m]", "tau_r [N m]")):
        ax.plot(t, col(taus, i), color="tab:blue", lw=1.6, label="demand")
        if applied:
            ax.plot(t[: len(applied)], col(applied, i), color="tab:orange", lw=1.0, ls="--",
                    label="applied (actuators)")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_ylabel(name)
        ax.grid(True)
    axes[-1].set_xlabel("t [s]")
    save(fig, "torques")

    if ratios:
        fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
        offset = 0
        for ax, names, channel in zip(axes, (SURGE_PARAMS, PITCH_PARAMS, YAW_PARAMS), ("surge", "pitch", "yaw")):
            for j, name in enumerate(names):
                ax.plot(t[: len(ratios)], [row[offset + j] for row in ratios], label=name)
            offset += len(names)
            ax.set_ylabel(f"{channel}: estimate / true")
            ax.grid(True)
            ax.legend(fontsize=6, ncol=3)
        axes[-1].set_xlabel("t [s]")
        save(fig, "estimates")
    return paths


def _draw_plan(ax, plan, plt) -> None:
    """The planned path, its waypoints and their acceptance circles (plan view: east right, north up)."""
    ax.plot([p[1] for p in plan], [p[0] for p in plan], **PLAN_STYLE)
    ax.plot([p[1] for p in plan[1:]], [p[0] for p in plan[1:]], "ko", ms=4, label="waypoints", zorder=4)
    for k, p in enumerate(plan[1:], start=1):
        if p[3] > 0:
            ax.add_patch(plt.Circle((p[1], p[0]), p[3], fill=False, ls=":", color="k", lw=0.8,
                                    label="acceptance radius" if k == 1 else None))
