"""The allocation's closed-form paths (``autopilot.core.allocation.allocate``), compiled.

A fin-less layout's unconstrained least-squares allocation is linear: ``cmd = K @ tau`` for
``tau = (X, M, N)`` (``K``: n x 3) and the wrench is ``B @ cmd`` (``B``: 6 x n, rows X Y Z K M N);
``lo, hi``: the command limits. :func:`linear_allocate` takes the unconstrained optimum when it is
inside every limit, and a decoupled layout's saturated optimum in closed form (``axis[a]``: the
one axis, 0 surge, 1 pitch, 2 yaw, actuator ``a`` serves; ``axis[0] < 0``: not decoupled). The
active-set solver of the other cases stays in :mod:`autopilot.core.allocation` (numpy).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: :func:`linear_allocate` results
FAST, CLOSED, SOLVER = 0, 1, 2
#: the wrench rows of X, M, N (the commanded axes)
ROW_X, ROW_M, ROW_N = 0, 4, 5


@njit(cache=True)
def _wrench(B, cmd, wrench):
    for row in range(6):
        acc = 0.0
        for a in range(cmd.shape[0]):
            acc = acc + B[row, a] * cmd[a]
        wrench[row] = acc


@njit(cache=True)
def clipped_wrench(cmd, B, lo, hi, clip, wrench):
    """``wrench`` = ``B @ cmd`` with each command first limited to ``[lo, hi]`` when ``clip`` (as real
    actuators do): what commands produce (``allocation.achieved_wrench``'s fin-less path)."""
    if clip:
        for a in range(cmd.shape[0]):
            c = cmd[a]
            cmd[a] = lo[a] if c < lo[a] else (hi[a] if c > hi[a] else c)
    _wrench(B, cmd, wrench)


@njit(cache=True)
def _reproduced(t0, t1, t2, wrench):
    """The wrench reproduces the demand (each axis within 1e-6 of 1 + |demand|)."""
    return (abs(t0 - wrench[ROW_X]) <= 1e-6 * (1.0 + abs(t0)) and abs(t1 - wrench[ROW_M]) <= 1e-6 * (1.0 + abs(t1))
            and abs(t2 - wrench[ROW_N]) <= 1e-6 * (1.0 + abs(t2)))


@njit(cache=True)
def linear_allocate(t0, t1, t2, K, B, lo, hi, axis, cmd, wrench):
    """``(how, saturated)`` for the demand ``(t0, t1, t2)`` [N, N m, N m]: ``FAST`` (the unconstrained
    optimum, inside every limit and reproducing the demand), ``CLOSED`` (a decoupled layout's
    saturated optimum: each group that leaves its limits at the limit in the direction of its axis'
    demand, the others unconstrained) or ``SOLVER`` (neither: the active-set solver decides).
    ``cmd`` (n) and ``wrench`` (6) are filled for the first two."""
    n = K.shape[0]
    out_u = out_q = out_r = False
    for a in range(n):
        c = K[a, 0] * t0 + K[a, 1] * t1 + K[a, 2] * t2
        cmd[a] = c
        if c < lo[a] or c > hi[a]:
            i = axis[a]
            out_u = out_u or i == 0
            out_q = out_q or i == 1
            out_r = out_r or i == 2
            if i < 0:
                return SOLVER, False
    if not (out_u or out_q or out_r):
        _wrench(B, cmd, wrench)
        return (FAST, False) if _reproduced(t0, t1, t2, wrench) else (SOLVER, False)
    for a in range(n):
        i = axis[a]
        if (out_u and i == 0) or (out_q and i == 1) or (out_r and i == 2):
            ti = t0 if i == 0 else (t1 if i == 1 else t2)
            cmd[a] = hi[a] if (K[a, i] > 0.0) == (ti > 0.0) else lo[a]
    _wrench(B, cmd, wrench)
    return CLOSED, not _reproduced(t0, t1, t2, wrench)


@njit(cache=True)
def achieved_of(t0, t1, t2, K, B, lo, hi, axis, achieved):
    """:func:`linear_allocate`'s result for the tick: ``achieved`` = the (X, M, N) it produces."""
    cmd, wrench = np.empty(K.shape[0]), np.empty(6)
    how, saturated = linear_allocate(t0, t1, t2, K, B, lo, hi, axis, cmd, wrench)
    achieved[0], achieved[1], achieved[2] = wrench[ROW_X], wrench[ROW_M], wrench[ROW_N]
    return how, saturated
