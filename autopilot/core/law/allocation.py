"""The allocation's closed-form paths (``autopilot.core.allocation.allocate``), compiled.

``K`` (n x 3): the unconstrained least-squares allocation of (X, M, N) to the n actuators;
``Brows`` (3 x n): what each actuator produces per unit command; ``alo, ahi``: the command limits.
The active-set solver of coupled layouts stays in :mod:`autopilot.core.allocation` (numpy).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def fast_allocate(t0, t1, t2, K, Brows, alo, ahi, out):
    """``allocation._fast_allocate`` of a fin-less layout: ``out`` = achieved (X, M, N); False
    where the unconstrained optimum leaves a limit or does not reproduce the demand."""
    n = K.shape[0]
    cmd = np.empty(n)
    for a in range(n):
        c = K[a, 0] * t0 + K[a, 1] * t1 + K[a, 2] * t2
        if c < alo[a] or c > ahi[a]:
            return False
        cmd[a] = c
    for row in range(3):
        acc = 0.0
        for a in range(n):
            acc = acc + Brows[row, a] * cmd[a]
        out[row] = acc
    if abs(t0 - out[0]) > 1e-6 * (1.0 + abs(t0)):
        return False
    if abs(t1 - out[1]) > 1e-6 * (1.0 + abs(t1)):
        return False
    if abs(t2 - out[2]) > 1e-6 * (1.0 + abs(t2)):
        return False
    return True


@njit(cache=True)
def saturated_allocate(t0, t1, t2, K, Brows, alo, ahi, axis, out):
    """``allocation._saturated_allocate`` of a decoupled layout (``axis[a]``: the axis actuator
    ``a`` serves): ``out`` = achieved (X, M, N); returns (solved, saturated), solved False where
    no limit is left (the active-set solver's case)."""
    n = K.shape[0]
    cmd = np.empty(n)
    out_u = out_q = out_r = False
    for a in range(n):
        c = K[a, 0] * t0 + K[a, 1] * t1 + K[a, 2] * t2
        cmd[a] = c
        if c < alo[a] or c > ahi[a]:
            if axis[a] == 0:
                out_u = True
            elif axis[a] == 1:
                out_q = True
            else:
                out_r = True
    if not (out_u or out_q or out_r):
        return False, False
    for a in range(n):
        i = axis[a]
        if (out_u and i == 0) or (out_q and i == 1) or (out_r and i == 2):
            ti = t0 if i == 0 else (t1 if i == 1 else t2)
            cmd[a] = ahi[a] if (K[a, i] > 0.0) == (ti > 0.0) else alo[a]
    for row in range(3):
        acc = 0.0
        for a in range(n):
            acc = acc + Brows[row, a] * cmd[a]
        out[row] = acc
    sat = (abs(t0 - out[0]) > 1e-6 * (1.0 + abs(t0)) or abs(t1 - out[1]) > 1e-6 * (1.0 + abs(t1))
           or abs(t2 - out[2]) > 1e-6 * (1.0 + abs(t2)))
    return True, sat
