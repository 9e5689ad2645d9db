"""PNG plots of a run, in the manner of the paper's Figs. 2-11 (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

from autopilot.core.controller import PITCH_PARAMS, SURGE_PARAMS, YAW_PARAMS
from autopilot.core.virtual_controls import wrap_angle


def write_plots(t, states, refs, taus, ratios, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write trajectory_3d, trajectory_plan, position_errors, angle_errors, torques, estimates PNGs.

    ``states``/``refs`` are sequences of 10-state tuples (SI), ``taus`` of (tau_u, tau_q, tau_r),
    ``ratios`` of the 22 estimate ratios per step (may be empty). Returns the paths written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    ax.plot(col(refs, 1), col(refs, 0), col(refs, 2), "r--", label="reference")
    ax.plot(col(states, 1), col(states, 0), col(states, 2), "b", label="vehicle")
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_zlabel("z depth [m]")
    ax.invert_zaxis()
    ax.legend()
    save(fig, "trajectory_3d")

    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(col(refs, 1), col(refs, 0), "r--", label="reference")
    ax.plot(col(states, 1), col(states, 0), "b", label="vehicle")
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.axis("equal")
    ax.legend()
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
    for ax in axes:
        ax.grid(True)
    axes[-1].set_xlabel("t [s]")
    save(fig, "angle_errors")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, i, name in zip(axes, range(3), ("tau_u [N]", "tau_q [N m]", "tau_r [N m]")):
        ax.plot(t, col(taus, i))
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
