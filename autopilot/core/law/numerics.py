"""Numerical primitives the compiled law shares with CPython, bit for bit."""

from __future__ import annotations

import ctypes
import ctypes.util
from math import copysign, pi

import llvmlite.binding
from numba import njit, types

# CPython's ``float ** y`` calls libm's pow, which is not always correctly rounded (about 1 in
# 1,000 squares differ from x * x by one ulp), and LLVM rewrites a pow it recognises into x * x:
# the law calls libm's pow under a name LLVM does not know, so it matches CPython bit for bit.
_LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
llvmlite.binding.add_symbol("autopilot_batch_libm_pow", ctypes.cast(_LIBM.pow, ctypes.c_void_p).value)
py_pow = types.ExternalFunction("autopilot_batch_libm_pow", types.float64(types.float64, types.float64))

#: Pitch beyond which the model's psi' = r / cos(theta) makes the controller meaningless [rad].
PITCH_SINGULARITY_GUARD_RAD = 1.40


@njit(cache=True)
def wrap_angle(a):
    """An angle [rad] wrapped into (-pi, pi]: CPython's ``math.remainder(a, 2 pi)`` (exact, fmod based)."""
    y = 2.0 * pi
    absx = abs(a)
    m = absx % y
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * ((0.5 * (absx - m)) % y)
    r = copysign(1.0, a) * r
    return pi if r == -pi else r
