"""The compiled closed-loop step of a batch: ``run_scenario``'s loop body, run after run.

Each run is flown alone, in order, on its own rows of the batch's arrays (a scalar loop per run,
compiled once): measured on these machines this costs the same per vehicle-step at N = 1 as at
N = 1024, where the array-over-the-batch form needs N >= 1024 to come close.

A step is split in two phases around the allocation: ``A`` (navigation errors, reference sample,
controller torques, the allocation's fast path) and ``B`` (adaptation, metrics, recording, plant
step). A run whose step needs the allocation's active-set solver, or (actuator-aware) whose demand
exceeds an axis' capacity, stops between them as ``PENDING``; Python finishes that step with the
scalar code (:func:`autopilot.core.allocation.allocate`; with awareness the scalar controller's
whole step, steering priority and adaptation freeze included) and the run resumes at phase ``B``.
"""

from __future__ import annotations

from math import sqrt

import numpy as np
from numba import njit

from autopilot.core.law.allocation import fast_allocate, saturated_allocate
from autopilot.core.law.numerics import py_pow
from autopilot.core.law.plant import (
    W_AWARE, W_DT, W_LIMITS, W_NAV, W_NP, current_ned, plant_step, ref_rate, ref_step,
)
from autopilot.core.law.torque import G_CAP_Q, G_CAP_R, G_DZ, G_LEAK, N_TERMS, OK, adapt_channels, controller_eval

#: run status of the batch
RUNNING, PENDING, FAILED = 0, 1, 2

# integer per-run columns: step, status, last step with error >= 1 m / >= 0.1 m (-1: none), first
# step of the steady-error window, steps of the run, Gauss-Markov errors started
I_K, I_STATUS, I_LAST1, I_LAST01, I_STEADY0, I_STEPS, I_MINIT = range(7)
# ... and the steps whose allocation (solved here) could not reproduce the demand
I_SAT = 7
N_INT = 8
# float per-run columns: (unused), steady-error sum [m], peak |tau_u|, |tau_q|, |tau_r|,
# estimate ratio min / max, last position error [m]
F_SPARE, F_SSUM, F_PU, F_PQ, F_PR, F_RMIN, F_RMAX, F_ERR = range(8)
N_FLOAT = 8
# navigation-error parameter planes of ``navp`` (N, 7, 10): white sigma, bias, Markov a, b, std,
# output quantum, latency [ticks]
NAV_NOISE, NAV_BIAS, NAV_A, NAV_B, NAV_STD, NAV_QUANTUM, NAV_DELAY = range(7)
N_NAV = 7


# columns of the recording of one run (``rec``, steps x REC_COLS): true state, reference, navigation
# solution, demanded and applied torques, 22 estimate ratios
REC_STATE, REC_REF, REC_NAV, REC_TAU, REC_APPLIED, REC_RATIO = 0, 10, 20, 30, 33, 36
REC_COLS = 58


@njit(cache=True, inline="always")
def phase_a(i, ints, s, sd, sdd, nav, gains, world, est, K, Brows, alo, ahi, axis,
            navp, markov, hist, draws, draw_k0, gid, bsd, bsdd, Y, sig, tau, ach, applied, frozen, cur, terms):
    """Navigation, reference sample, torques and fast allocation of run ``i``'s step: its new status."""
    w = world[i]
    j = ints[i, I_K] - draw_k0
    if w[W_NAV] != 0.0:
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
    else:
        for c in range(10):
            nav[i, c] = s[i, c]
    g = gid[i]
    for c in range(10):  # the reference sample of this step, shared by the runs of one reference
        sd[i, c] = bsd[g, j, c]
        sdd[i, c] = bsdd[g, j, c]
    status, tu, tq, tr = controller_eval(nav[i], sd[i], sdd[i], gains[i], est[i], cur, Y[i], sig[i], terms, cur[3:])
    if status != OK:
        return FAILED
    tau[i, 0], tau[i, 1], tau[i, 2] = tu, tq, tr
    frozen[i, 0] = frozen[i, 1] = frozen[i, 2] = 0.0
    applied[i, 0], applied[i, 1], applied[i, 2] = tu, tq, tr
    if w[W_AWARE] != 0.0 and (abs(tr) > gains[i, G_CAP_R] or abs(tq) > gains[i, G_CAP_Q]):
        return PENDING  # beyond an axis' capacity: the scalar controller steps (its steering priority, freeze)
    if w[W_LIMITS] != 0.0 or w[W_AWARE] != 0.0:
        if not fast_allocate(tu, tq, tr, K, Brows, alo, ahi, ach[i]):
            if w[W_AWARE] != 0.0 or axis[0] < 0:
                return PENDING  # the active-set solver's case: Python allocates
            solved, sat = saturated_allocate(tu, tq, tr, K, Brows, alo, ahi, axis, ach[i])
            if not solved:
                return PENDING
            ints[i, I_SAT] += sat
        if w[W_LIMITS] != 0.0:  # the plant gets what the actuators produce
            applied[i, 0], applied[i, 1], applied[i, 2] = ach[i, 0], ach[i, 1], ach[i, 2]
    return RUNNING


@njit(cache=True, inline="always")
def phase_b(i, ints, flts, s, sd, plant, gains, world, est, lo, hi, gamma, nom22, truth,
            Y, sig, tau, applied, frozen, nav, rec, rec_on, wk):
    """Adaptation, metrics, recording and plant step of run ``i``'s step."""
    w = world[i]
    dt = w[W_DT]
    g = gains[i]
    adapt_channels(est[i], lo[i], hi[i], gamma[i], nom22[i], Y[i], sig[i], frozen[i], dt, g[G_DZ], g[G_LEAK])
    k = ints[i, I_K]
    err = sqrt(py_pow(s[i, 0] - sd[i, 0], 2.0) + py_pow(s[i, 1] - sd[i, 1], 2.0) + py_pow(s[i, 2] - sd[i, 2], 2.0))
    if err >= 1.0:
        ints[i, I_LAST1] = k
    if err >= 0.1:
        ints[i, I_LAST01] = k
    if k >= ints[i, I_STEADY0]:
        flts[i, F_SSUM] = flts[i, F_SSUM] + err
    flts[i, F_ERR] = err
    for c in range(3):
        a = abs(tau[i, c])
        if a > flts[i, F_PU + c]:
            flts[i, F_PU + c] = a
    for j in range(22):
        ratio = est[i, j] / truth[i, j]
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
    cn, ce, cd = current_ned(w, k * dt)  # the harness's t = k dt
    plant_step(s[i], applied[i, 0], applied[i, 1], applied[i, 2], plant[i], cn, ce, cd, dt, int(w[W_NP]), wk)
    ints[i, I_K] = k + 1


# nogil: a Dask worker started with several threads (dask worker --nthreads N) flies its chunks side by side
@njit(cache=True, nogil=True)
def advance(k_stop, ints, flts, s, sd, sdd, nav, plant, gains, world, est, lo, hi, gamma, nom22,
            truth, K, Brows, alo, ahi, axis, navp, markov, hist, draws, draw_k0, gid, bsd, bsdd, Y, sig, tau, ach, applied,
            frozen, rec, rec_on):
    """Fly every running run up to step ``k_stop`` (or its last step); a ``PENDING`` run first
    finishes its step with the ``applied`` / ``frozen`` Python wrote. Returns the pending count."""
    wk = np.empty((5, 10))
    cur = np.zeros(6)  # no current estimate in the batch (3), and its rate (3)
    terms = np.empty(N_TERMS)
    pending = 0
    for i in range(ints.shape[0]):
        stop = min(k_stop, ints[i, I_STEPS])
        if ints[i, I_STATUS] == PENDING:
            ints[i, I_STATUS] = RUNNING
            phase_b(i, ints, flts, s, sd, plant, gains, world, est, lo, hi, gamma, nom22, truth,
                    Y, sig, tau, applied, frozen, nav, rec, rec_on and i == 0, wk)
        while ints[i, I_STATUS] == RUNNING and ints[i, I_K] < stop:
            st = phase_a(i, ints, s, sd, sdd, nav, gains, world, est, K, Brows, alo, ahi, axis,
                         navp, markov, hist, draws, draw_k0, gid, bsd, bsdd, Y, sig, tau, ach, applied, frozen,
                         cur, terms)
            if st != RUNNING:
                ints[i, I_STATUS] = st
                pending += st == PENDING
                break
            phase_b(i, ints, flts, s, sd, plant, gains, world, est, lo, hi, gamma, nom22, truth,
                    Y, sig, tau, applied, frozen, nav, rec, rec_on and i == 0, wk)
    return pending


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
