"""The compiled closed-loop step of a batch: ``run_scenario``'s loop body, run after run.

Each run is flown alone, in order, on its own rows of the batch's arrays (a scalar loop per run,
compiled once): measured on these machines this costs the same per vehicle-step at N = 1 as at
N = 1024, where the array-over-the-batch form needs N >= 1024 to come close.

A step is split in two phases around the allocation: ``A`` (navigation errors, reference sample,
the controller tick's first half :func:`autopilot.core.law.step.controller_begin`, the allocation's
fast path and closed form) and ``B`` (the tick's second half ``controller_finish``: adaptation with
the freeze, current estimate; metrics, recording, plant step with the thrusters' dynamics). A run
whose step needs the allocation's active-set solver (a saturated demand on a coupled layout) stops
between them as ``PENDING``; Python allocates (:func:`autopilot.core.allocation.allocate`) and the
run resumes at phase ``B``. The controller is the one the daemon runs: the same compiled functions.
"""

from __future__ import annotations

from math import sqrt

import numpy as np
from numba import njit

from autopilot.core.law.numerics import py_pow
from autopilot.core.law.pid import P_ON, pid_begin, pid_finish
from autopilot.core.law.plant import (
    W_AWARE, W_CONV, W_DT, W_LIMITS, W_NAV, W_NP, W_THRUST, W_TLAG, W_TRATE, current_ned, plant_step, plant_step_thrusters,
    ref_rate, ref_step,
)
from autopilot.core.law.step import (
    ALLOC_FAST, ALLOC_SOLVER, MEM_CNED, allocate_decoupled, controller_begin, controller_finish, freeze_flags,
)
from autopilot.core.law.torque import N_TERMS, OK

#: run status of the batch
RUNNING, PENDING, FAILED = 0, 1, 2

# integer per-run columns: step, status, last step with error >= 1 m / >= 0.1 m (-1: none), first
# step of the steady-error window, steps of the run, Gauss-Markov errors started
I_K, I_STATUS, I_LAST1, I_LAST01, I_STEADY0, I_STEPS, I_MINIT = range(7)
# ... and the steps whose allocation (solved here) could not reproduce the demand; the steps at
# which some channel's adaptation was frozen, and at which the steering priority braked
I_SAT, I_FROZEN, I_BRAKED = 7, 8, 9
# ... and the last step with error >= the run's converged_below_m (-1: none)
I_LASTC = 10
N_INT = 11
# float per-run columns: the steering priority braked this step (1/0), steady-error sum [m], peak |tau_u|, |tau_q|, |tau_r|,
# estimate ratio min / max, last position error [m]
F_BRAKED, F_SSUM, F_PU, F_PQ, F_PR, F_RMIN, F_RMAX, F_ERR = range(8)
# ... and the sum over the steady window of the squared navigation position error [m^2]
F_NAVSQ = 8
N_FLOAT = 9
# navigation-error parameter planes of ``navp`` (N, 7, 10): white sigma, bias, Markov a, b, std,
# output quantum, latency [ticks]
NAV_NOISE, NAV_BIAS, NAV_A, NAV_B, NAV_STD, NAV_QUANTUM, NAV_DELAY = range(7)
N_NAV = 7


# columns of the recording of one run (``rec``, steps x REC_COLS): true state, reference, navigation
# solution, demanded and applied torques, 22 estimate ratios, the controller's current estimate
REC_STATE, REC_REF, REC_NAV, REC_TAU, REC_APPLIED, REC_RATIO, REC_CURRENT = 0, 10, 20, 30, 33, 36, 58
REC_COLS = 61


@njit(cache=True, inline="always")
def _navigation(i, ints, s, nav, world, navp, markov, hist, draws, j):
    """Run ``i``'s navigation solution of this tick: the true state with its errors, or the truth."""
    if world[i, W_NAV] == 0.0:
        for c in range(10):
            nav[i, c] = s[i, c]
        return
    if ints[i, I_MINIT] == 0:  # stationary start of the Gauss-Markov errors
        for c in range(10):
            markov[i, c] = navp[i, NAV_STD, c] * draws[i, j, 10 + c]
        ints[i, I_MINIT] = 1
    k = ints[i, I_K]
    hl = hist.shape[1]
    for c in range(10):  # the true state of this tick joins the latency history
        hist[i, k % hl, c] = s[i, c]
    for c in range(10):
        old = hist[i, max(0, k - int(navp[i, NAV_DELAY, c])) % hl, c]
        value = old + navp[i, NAV_BIAS, c] + markov[i, c] + navp[i, NAV_NOISE, c] * draws[i, j, c]
        q = navp[i, NAV_QUANTUM, c]
        if q > 0:
            value = q * round(value / q)
        nav[i, c] = value
    for c in range(10):
        markov[i, c] = navp[i, NAV_A, c] * markov[i, c] + navp[i, NAV_B, c] * draws[i, j, 10 + c]


@njit(cache=True, inline="always")
def phase_a(i, ints, flts, s, sd, sdd, nav, nominal, gains, world, ctl, alloc, navp, markov, hist, draws, draw_k0, gid,
            bsd, bsdd, wk, terms, out):
    """Navigation, reference sample, the controller tick's first half and the allocation's float
    paths of run ``i``'s step: its new status (``PENDING``: the active-set solver must allocate)."""
    est, lo, hi, gamma, nom22, mem, Y, sig, cur_rate, sused, tau, ach, applied, capp, frozen, pgain, pmem = ctl
    K, Brows, alo, ahi, axis = alloc
    w = world[i]
    j = ints[i, I_K] - draw_k0
    _navigation(i, ints, s, nav, world, navp, markov, hist, draws, j)
    g = gid[i]
    for c in range(10):  # the reference sample of this step, shared by the runs of one reference
        sd[i, c] = bsd[g, j, c]
        sdd[i, c] = bsdd[g, j, c]
    if pgain[i, P_ON] != 0.0:  # the PID baseline (autopilot/core/law/pid.py) in place of the adaptive law
        status = pid_begin(nav[i], sd[i], sdd[i], pgain[i], nominal[i], pmem[i], sused[i], out)
    else:
        status = controller_begin(nav[i], sd[i], sdd[i], w[W_DT], gains[i], nominal[i], est[i], nom22[i], mem[i], Y[i],
                                  sig[i], terms, cur_rate[i], sused[i], out)
    if status != OK:
        return FAILED
    tu, tq, tr = out[0], out[1], out[2]
    tau[i, 0], tau[i, 1], tau[i, 2] = tu, tq, tr
    for c in range(3):
        applied[i, c] = tau[i, c]
        capp[i, c] = tau[i, c]
        frozen[i, c] = 0.0
    flts[i, F_BRAKED] = out[3]
    if out[3] != 0.0:
        ints[i, I_BRAKED] += 1
    if w[W_LIMITS] != 0.0 or w[W_AWARE] != 0.0:
        how = allocate_decoupled(tu, tq, tr, K, Brows, alo, ahi, axis, ach[i])
        if how == ALLOC_SOLVER:
            return PENDING
        _allocated(i, ints, w, tau, ach, applied, capp, frozen, how != ALLOC_FAST)
    if out[3] != 0.0:  # the surge law's torque was overridden: its gradient no longer describes tau_u
        frozen[i, 0] = 1.0
    return RUNNING


@njit(cache=True, inline="always")
def _allocated(i, ints, w, tau, ach, applied, capp, frozen, closed_form):
    """What the allocation ``ach[i]`` means for run ``i``: the plant's forces (with limits), the
    controller's applied torques and freeze (when aware), the saturated-step count."""
    freeze_flags(tau[i], ach[i], frozen[i])
    if closed_form and (frozen[i, 0] != 0.0 or frozen[i, 1] != 0.0 or frozen[i, 2] != 0.0):
        ints[i, I_SAT] += 1
    if w[W_AWARE] != 0.0:
        for c in range(3):
            capp[i, c] = ach[i, c]
    else:
        for c in range(3):
            frozen[i, c] = 0.0
    if w[W_LIMITS] != 0.0:  # the plant gets what the actuators produce
        for c in range(3):
            applied[i, c] = ach[i, c]


@njit(cache=True, inline="always")
def phase_b(i, ints, flts, s, sd, plant, gains, world, ctl, forces, nav, rec, rec_on, wk):
    """The controller tick's second half, metrics, recording and plant step of run ``i``'s step."""
    est, lo, hi, gamma, nom22, mem, Y, sig, cur_rate, sused, tau, ach, applied, capp, frozen, pgain, pmem = ctl
    w = world[i]
    dt = w[W_DT]
    if pgain[i, P_ON] != 0.0:
        any_frozen = pid_finish(frozen[i], dt, pmem[i])
    else:
        _, any_frozen = controller_finish(est[i], lo[i], hi[i], gamma[i], nom22[i], Y[i], sig[i], frozen[i], dt,
                                          gains[i], mem[i], cur_rate[i], capp[i])
    if any_frozen:
        ints[i, I_FROZEN] += 1
    k = ints[i, I_K]
    err = sqrt(py_pow(s[i, 0] - sd[i, 0], 2.0) + py_pow(s[i, 1] - sd[i, 1], 2.0) + py_pow(s[i, 2] - sd[i, 2], 2.0))
    if err >= 1.0:
        ints[i, I_LAST1] = k
    if err >= 0.1:
        ints[i, I_LAST01] = k
    if err >= w[W_CONV]:
        ints[i, I_LASTC] = k
    if k >= ints[i, I_STEADY0]:
        flts[i, F_SSUM] = flts[i, F_SSUM] + err
        if w[W_NAV] != 0.0:
            flts[i, F_NAVSQ] = flts[i, F_NAVSQ] + (py_pow(nav[i, 0] - s[i, 0], 2.0) + py_pow(nav[i, 1] - s[i, 1], 2.0)
                                                   + py_pow(nav[i, 2] - s[i, 2], 2.0))
    flts[i, F_ERR] = err
    for c in range(3):
        a = abs(tau[i, c])
        if a > flts[i, F_PU + c]:
            flts[i, F_PU + c] = a
    for j in range(22):
        ratio = est[i, j] / nom22[i, j]  # the estimate ratio (nom22: the nominal parameter vectors)
        if ratio < flts[i, F_RMIN]:
            flts[i, F_RMIN] = ratio
        if ratio > flts[i, F_RMAX]:
            flts[i, F_RMAX] = ratio
        if rec_on:
            rec[k, REC_RATIO + j] = ratio
    if rec_on:
        for c in range(10):
            rec[k, REC_STATE + c] = s[i, c]
            rec[k, REC_REF + c] = sd[i, c]
            rec[k, REC_NAV + c] = nav[i, c]
        for c in range(3):
            rec[k, REC_TAU + c] = tau[i, c]
            rec[k, REC_APPLIED + c] = applied[i, c]
            rec[k, REC_CURRENT + c] = mem[i, MEM_CNED + c]
    cn, ce, cd = current_ned(w, k * dt)  # the harness's t = k dt
    if w[W_THRUST] != 0.0:
        plant_step_thrusters(s[i], forces[i], applied[i], w[W_TRATE:W_TRATE + 3], w[W_TLAG], plant[i], cn, ce, cd, dt,
                             int(w[W_NP]), wk)
    else:
        plant_step(s[i], applied[i, 0], applied[i, 1], applied[i, 2], plant[i], cn, ce, cd, dt, int(w[W_NP]), wk)
    ints[i, I_K] = k + 1


# nogil: a Dask worker started with several threads (dask worker --nthreads N) flies its chunks side by side
@njit(cache=True, nogil=True)
def advance(k_stop, ints, flts, s, sd, sdd, nav, plant, nominal, gains, world, ctl, forces, alloc,
            navp, markov, hist, draws, draw_k0, gid, bsd, bsdd, rec, rec_on):
    """Fly every running run up to step ``k_stop`` (or its last step); a ``PENDING`` run first
    finishes its step with the allocation Python wrote (``_allocated``). Returns the pending count.

    ``ctl``: the controllers' arrays, one row per run (est, lo, hi, gamma, nominal 22, mem, Y, sig,
    current-estimate rate, the state the law saw, demand, allocation, plant forces, the controller's
    applied torques, freeze flags; the PID baseline's gains row, ``P_ON`` 0 for the adaptive law, and
    its memory); ``alloc``: the layout's (K, Brows, lo, hi, axis)."""
    wk = np.empty((5, 10))
    terms = np.empty(N_TERMS)
    out = np.zeros(14)
    pending = 0
    for i in range(ints.shape[0]):
        stop = min(k_stop, ints[i, I_STEPS])
        if ints[i, I_STATUS] == PENDING:
            ints[i, I_STATUS] = RUNNING
            phase_b(i, ints, flts, s, sd, plant, gains, world, ctl, forces, nav, rec, rec_on and i == 0, wk)
        while ints[i, I_STATUS] == RUNNING and ints[i, I_K] < stop:
            st = phase_a(i, ints, flts, s, sd, sdd, nav, nominal, gains, world, ctl, alloc, navp, markov, hist, draws,
                         draw_k0, gid, bsd, bsdd, wk, terms, out)
            if st != RUNNING:
                ints[i, I_STATUS] = st
                pending += st == PENDING
                break
            phase_b(i, ints, flts, s, sd, plant, gains, world, ctl, forces, nav, rec, rec_on and i == 0, wk)
    return pending


@njit(cache=True)
def resolve_allocated(i, flts, world, ctl):
    """A ``PENDING`` run's step after Python's allocation: with awareness, the controller's
    allocation (written into ``ach[i]``) sets its applied torques and freeze; Python has written
    the plant's forces into ``applied[i]``. Then :func:`advance` resumes the run at phase B."""
    est, lo, hi, gamma, nom22, mem, Y, sig, cur_rate, sused, tau, ach, applied, capp, frozen, pgain, pmem = ctl
    if world[i, W_AWARE] != 0.0:
        freeze_flags(tau[i], ach[i], frozen[i])
        for c in range(3):
            capp[i, c] = ach[i, c]
    if flts[i, F_BRAKED] != 0.0:
        frozen[i, 0] = 1.0


@njit(cache=True, nogil=True)
def reference_block(m, gsd, gtref, gnominal, grefc, gdt, gnr, bsd, bsdd):
    """The next ``m`` reference samples (state, exact rate) of each distinct reference ``g``: the
    virtual vehicle does not depend on the run, so the runs that share one step it once."""
    wk = np.empty((5, 10))
    no_schedule = np.zeros((0, 2))  # the batch flies no depth schedule (setup leaves those to the harness)
    for g in range(gsd.shape[0]):
        for j in range(m):
            t = gtref[g]
            for c in range(10):
                bsd[g, j, c] = gsd[g, c]
            ref_rate(t, gsd[g], gnominal[g], grefc[g], no_schedule, t, wk[0])
            for c in range(10):
                bsdd[g, j, c] = wk[0, c]
            gtref[g] = ref_step(gsd[g], t, gnominal[g], grefc[g], no_schedule, gdt[g], gnr[g], wk, True)
