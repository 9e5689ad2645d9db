"""Fly a batch of prepared runs through the compiled loop; their metrics as the harness sums them up.

:func:`fly` packs the runs' numbers into arrays, advances the batch in blocks of steps (each
distinct reference trajectory is stepped once per block, and the navigation errors' random numbers
are drawn per block from each run's own generator, so memory stays bounded and the draws are those
the scalar harness makes), finishes the steps the compiled loop leaves PENDING (the active-set allocation) in Python, and
returns per run a :class:`BatchOutcome`: the summary figures ``run_scenario`` would report, or
``failed`` with the error the scalar controller raises on that step's inputs.
"""

from __future__ import annotations

import gc
from math import sqrt
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from autopilot.core.allocation import allocate
from autopilot.core.controller import ReferenceSample
from autopilot.core.law.pid import N_PID_GAINS, N_PID_MEM
from autopilot.core.law.step import N_MEM
from autopilot.core.law.plant import N_REF, N_WORLD, W_NR
from autopilot.core.law.torque import N_GAINS
from autopilot.sim.loop_shared import STEADY_FRACTION, through_actuators

from . import closed_loop as cl
from .closed_loop import FAILED, PENDING
from .setup import RunSetup, gains_row, reference_row, world_row

#: Steps per block: the navigation draws of a block take N x BLOCK x 20 doubles, at most
#: BLOCK_RUN_STEPS x 20 (20 MB); small batches take longer blocks (up to MAX_BLOCK_STEPS), since each
#: block costs a kernel call from Python (tens of us: at N = 1, 128-step blocks added 0.5 us a step).
BLOCK_STEPS = 128
BLOCK_RUN_STEPS = 128 * 1024
MAX_BLOCK_STEPS = 4096


def block_steps(n: int) -> int:
    """Steps per block for a batch of ``n`` runs."""
    return max(BLOCK_STEPS, min(MAX_BLOCK_STEPS, BLOCK_RUN_STEPS // max(1, n)))


@dataclass
class BatchOutcome:
    failed: bool
    #: the error the scalar controller raises at the failing step (None: re-fly the run to know)
    error: BaseException | None = None
    summary: dict[str, Any] = field(default_factory=dict)  #: the harness's metric figures
    record: np.ndarray | None = None  #: steps x REC_COLS of the first run, when recorded
    saturated_steps: int = 0  #: steps at which the allocation could not reproduce the demand


class Batch:
    """The arrays of a batch of runs (rows in the order of ``setups``)."""

    def __init__(self, setups: list[RunSetup], record_first: bool = False, block_steps: int = BLOCK_STEPS):
        n = len(setups)
        self.block = int(block_steps)
        self.setups = setups
        self.ints = np.zeros((n, cl.N_INT), dtype=np.int64)
        self.flts = np.zeros((n, cl.N_FLOAT))
        self.s = np.array([su.plant.state for su in setups], dtype=float).reshape(n, 10)
        self.sd = np.array([su.reference.sd for su in setups], dtype=float).reshape(n, 10)
        self.plant = np.array([_params(su.scenario.plant) for su in setups]).reshape(n, 11)
        self.nominal = np.array([_params(su.reference.params) for su in setups]).reshape(n, 11)
        self.refc = np.array([reference_row(su.reference) for su in setups]).reshape(n, N_REF)
        self.gains = np.array([gains_row(su.controller) for su in setups]).reshape(n, N_GAINS)
        self.world = np.array([world_row(su) for su in setups]).reshape(n, N_WORLD)
        ctrls = [su.controller for su in setups]
        self.est = np.array([c._est for c in ctrls]).reshape(n, 22)
        self.lo = np.array([c._lo for c in ctrls]).reshape(n, 22)
        self.hi = np.array([c._hi for c in ctrls]).reshape(n, 22)
        self.gamma = np.array([c._gamma for c in ctrls]).reshape(n, 22)
        self.nom22 = np.array([c._nominal for c in ctrls]).reshape(n, 22)
        self.mem = np.array([c._mem for c in ctrls]).reshape(n, N_MEM)
        # the PID baseline's gains and memory (autopilot/core/pid.py); zeros (P_ON = 0) for the adaptive law
        self.pgain = np.array([getattr(c, "pid_row", np.zeros(N_PID_GAINS)) for c in ctrls]).reshape(n, N_PID_GAINS)
        self.pmem = np.array([getattr(c, "pid_mem", np.zeros(N_PID_MEM)) for c in ctrls]).reshape(n, N_PID_MEM)
        self._allocation(setups)
        self._navigation(setups)
        self.sdd, self.nav = np.zeros((n, 10)), np.zeros((n, 10))
        self.Y, self.sig = np.zeros((n, 22)), np.zeros((n, 3))
        self.tau, self.ach, self.applied, self.frozen = (np.zeros((n, 3)) for _ in range(4))
        self.cur_rate, self.capp, self.sused = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 10))
        self.forces = np.array([su.plant.forces for su in setups], dtype=float).reshape(n, 3)
        self.ctl = (self.est, self.lo, self.hi, self.gamma, self.nom22, self.mem, self.Y, self.sig, self.cur_rate,
                    self.sused, self.tau, self.ach, self.applied, self.capp, self.frozen, self.pgain, self.pmem)
        steps = np.array([su.steps for su in setups], dtype=np.int64)
        self.ints[:, cl.I_STEPS] = steps
        self.ints[:, cl.I_LAST1] = self.ints[:, cl.I_LAST01] = self.ints[:, cl.I_LASTC] = -1
        self.ints[:, cl.I_STEADY0] = [min(k - 1, int(k * (1.0 - STEADY_FRACTION))) for k in steps.tolist()]
        self.flts[:, cl.F_PU:cl.F_PR + 1] = -1.0
        self.flts[:, cl.F_RMIN], self.flts[:, cl.F_RMAX] = np.inf, -np.inf
        self._references(setups)
        self.record_first = record_first
        self.saturated = np.zeros(n, dtype=np.int64)
        self.python_steps = np.zeros(n, dtype=np.int64)  #: steps Python finished (the active-set solver)
        self.rec = np.zeros((int(steps[0]) if record_first and n else 1, cl.REC_COLS))

    def _allocation(self, setups: list[RunSetup]) -> None:
        """The fin-less layout's linear fast path; every run must share it (the campaign's default layout)."""
        allocating = [su.layout._linear for su in setups if su.actuator_limits or su.actuator_aware]
        lin = allocating[0] if allocating else None
        if any((o.K, o.B, o.lo, o.hi) != (lin.K, lin.B, lin.lo, lin.hi) for o in allocating):
            raise ValueError("batch: every run that allocates must have the same actuator layout")
        if lin is None:
            self.K, self.Brows, self.alo, self.ahi = np.zeros((1, 3)), np.zeros((6, 1)), np.zeros(1), np.zeros(1)
            self.axis = np.full(1, -1, dtype=np.int64)
            return
        # a decoupled layout's saturated steps stay in the compiled loop (closed form); -1: Python solves them
        self.K, self.Brows, self.alo, self.ahi, self.axis = lin.arrays

    def _navigation(self, setups: list[RunSetup]) -> None:
        n = len(setups)
        self.navp = np.zeros((n, cl.N_NAV, 10))
        self.markov = np.zeros((n, 10))
        self.has_nav = [su.nav_errors is not None for su in setups]
        for i, su in enumerate(setups):
            if su.nav_errors is None:
                continue
            ne = su.nav_errors
            ne.reset(su.dt)  # as run_scenario does: tick 0, the generator seeded; its a, b are the model's
            sig = ne.model.signals
            self.navp[i, cl.NAV_NOISE] = [s.noise for s in sig]
            self.navp[i, cl.NAV_BIAS] = [s.bias for s in sig]
            self.navp[i, cl.NAV_A] = ne._a
            self.navp[i, cl.NAV_B] = ne._b
            self.navp[i, cl.NAV_STD] = [s.markov_std for s in sig]
            self.navp[i, cl.NAV_QUANTUM] = [s.quantum for s in sig]
            self.navp[i, cl.NAV_DELAY] = ne._delay
        self.draws = np.zeros((n if any(self.has_nav) else 1, self.block, 20))
        # the last true states, as many as the longest latency needs (tick k in slot k % length)
        self.hist = np.zeros((n if any(self.has_nav) else 1, int(self.navp[:, cl.NAV_DELAY].max(initial=0)) + 1, 10))

    def _references(self, setups: list[RunSetup]) -> None:
        """One virtual vehicle per distinct reference (parameters, start, law, step): ``gid`` per run."""
        keys: dict[tuple, int] = {}
        gid = []
        for i, su in enumerate(setups):
            key = (tuple(self.nominal[i]), tuple(self.sd[i]), tuple(self.refc[i]), su.reference.time, su.dt,
                   int(self.world[i, W_NR]))
            gid.append(keys.setdefault(key, len(keys)))
        self.gid = np.array(gid, dtype=np.int64)
        first = [gid.index(g) for g in range(len(keys))]
        self.gsd = self.sd[first].copy()
        self.gtref = np.array([setups[i].reference.time for i in first], dtype=float)
        self.gnominal, self.grefc = self.nominal[first].copy(), self.refc[first].copy()
        self.gdt = np.array([setups[i].dt for i in first], dtype=float)
        self.gnr = np.array([int(self.world[i, W_NR]) for i in first], dtype=np.int64)
        self.bsd = np.zeros((len(keys), self.block, 10))
        self.bsdd = np.zeros((len(keys), self.block, 10))

    def _draw(self, k0: int) -> None:
        """The block's reference samples, and the 20 normal draws per tick of steps ``k0 ...`` from
        each run's own generator."""
        k_max = int(self.ints[:, cl.I_STEPS].max())
        cl.reference_block(min(self.block, k_max - k0), self.gsd, self.gtref, self.gnominal, self.grefc, self.gdt,
                           self.gnr, self.bsd, self.bsdd)
        for i, su in enumerate(self.setups):
            m = min(self.block, su.steps - k0)
            if self.has_nav[i] and m > 0:
                self.draws[i, :m] = su.nav_errors._rng.standard_normal((m, 20))

    def run(self, progress=None) -> None:
        """Fly every run to its end; ``progress(k, steps)`` after each block (the first run's steps)."""
        k_max = int(self.ints[:, cl.I_STEPS].max()) if len(self.setups) else 0
        for k0 in range(0, k_max, self.block):
            self._draw(k0)
            while self._advance(k0 + self.block, k0):
                self._resolve_pending()
            if progress is not None:
                progress(k0, k_max)

    def _advance(self, k_stop: int, k0: int) -> int:
        return cl.advance(k_stop, self.ints, self.flts, self.s, self.sd, self.sdd, self.nav, self.plant, self.nominal,
                          self.gains, self.world, self.ctl, self.forces,
                          (self.K, self.Brows, self.alo, self.ahi, self.axis), self.navp, self.markov, self.hist,
                          self.draws, k0, self.gid, self.bsd, self.bsdd, self.rec, self.record_first)

    def _resolve_pending(self) -> None:
        """Each pending step's allocation by the active-set solver (a saturated demand on a layout
        without a closed form), as the harness's loop makes it: the controller's own (at the speed
        the law saw), and the plant's forces at the true speed; the run then resumes."""
        for i in np.flatnonzero(self.ints[:, cl.I_STATUS] == PENDING).tolist():
            su = self.setups[i]
            tau = tuple(float(v) for v in self.tau[i])
            u_ctrl, u_nav, u_true = float(self.sused[i, 5]), float(self.nav[i, 5]), float(self.s[i, 5])
            own = None
            if su.actuator_aware:
                own = allocate(su.layout, tau, u_ctrl)
                self.ach[i] = own.achieved
            if su.actuator_limits:
                applied, sat = through_actuators(su.layout, tau, u_nav, u_true, own if u_ctrl == u_nav else None)
                self.applied[i] = applied
                self.saturated[i] += bool(sat)
            cl.resolve_allocated(i, self.flts, self.world, self.ctl)
            self.python_steps[i] += 1

    def _scalar_inputs(self, i: int, su: RunSetup) -> ReferenceSample:
        """The scalar controller given run ``i``'s estimates; its reference sample of the step."""
        su.controller._est[:] = self.est[i]
        return ReferenceSample(tuple(self.sd[i].tolist()), tuple(self.sdd[i].tolist()))

    def _hand_back(self, i: int, su: RunSetup) -> None:
        """Run ``i``'s controller state and counters into its controller object (for the summary)."""
        ctrl = su.controller
        ctrl._est[:], ctrl._mem[:] = self.est[i], self.mem[i]
        if hasattr(ctrl, "pid_mem"):
            ctrl.pid_mem[:] = self.pmem[i]
        ctrl.frozen_steps = int(self.ints[i, cl.I_FROZEN])
        ctrl.steering_priority_steps = int(self.ints[i, cl.I_BRAKED])

    def outcomes(self) -> list[BatchOutcome]:
        out = []
        for i, su in enumerate(self.setups):
            self._hand_back(i, su)
            if self.ints[i, cl.I_STATUS] == FAILED:
                out.append(BatchOutcome(True, self._error(i, su)))
                continue
            rec = self.rec if (i == 0 and self.record_first) else None
            out.append(BatchOutcome(False, summary=self._summary(i, su), record=rec,
                                    saturated_steps=int(self.saturated[i] + self.ints[i, cl.I_SAT])))
        return out

    def _error(self, i: int, su: RunSetup) -> BaseException | None:
        """What ``run_scenario`` raises at run ``i``'s failing step: the scalar controller, given the
        kernel's estimates, evaluated on the kernel's inputs of that step (the same check raises)."""
        ctrl, ref = su.controller, self._scalar_inputs(i, su)
        try:
            seen = self.nav[i] if not np.all(np.isfinite(self.nav[i])) else self.sused[i]  # what the law saw
            ctrl.evaluate(tuple(seen.tolist()), ref)
        except Exception as exc:  # noqa: BLE001 - the run's failure, as the harness would report it
            return exc
        return None

    def _summary(self, i: int, su: RunSetup) -> dict[str, Any]:
        """The metric figures of ``harness.summarize`` for run ``i`` (same arithmetic)."""
        n, dt = su.steps, su.dt
        ints, flts = self.ints[i], self.flts[i]

        def settle(last: int) -> float | None:
            if last < 0:
                return 0 * dt
            return (last + 1) * dt if last + 1 < n else None

        start = int(ints[cl.I_STEADY0])
        return {
            "duration_s": n / su.rate_hz,
            "steps": n,
            "settle_time_1m_s": settle(int(ints[cl.I_LAST1])),
            "settle_time_0p1m_s": settle(int(ints[cl.I_LAST01])),
            "converged_below_m": su.converged_below_m,
            "settle_time_converged_s": settle(int(ints[cl.I_LASTC])),
            "nav_position_error_rms_m": (sqrt(float(flts[cl.F_NAVSQ]) / (n - start)) if su.nav_errors is not None
                                         else None),
            "final_position_error_m": float(flts[cl.F_ERR]),
            "steady_error_m": float(flts[cl.F_SSUM]) / (n - start),
            "peak_tau_u_N": float(flts[cl.F_PU]),
            "peak_tau_q_Nm": float(flts[cl.F_PQ]),
            "peak_tau_r_Nm": float(flts[cl.F_PR]),
            "estimate_ratio_min": float(flts[cl.F_RMIN]),
            "estimate_ratio_max": float(flts[cl.F_RMAX]),
            "steps_in_python": int(self.python_steps[i]),
        }


def fill_result(res, su: RunSetup, out: BatchOutcome) -> None:
    """The time series of a recorded run into ``res`` (a :class:`autopilot.sim.harness.SimResult`),
    as the harness's loop appends them, step by step. The cyclic garbage collector pauses meanwhile:
    these hundreds of thousands of new lists and tuples hold only floats, yet they would set it off
    again and again over the whole heap (about 40 % of a recorded 250 s run's time, measured)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        _fill(res, su, out)
    finally:
        if enabled:
            gc.enable()


def _fill(res, su: RunSetup, out: BatchOutcome) -> None:
    rec = out.record
    res.t = [k * su.dt for k in range(su.steps)]
    res.states = _rows(rec, cl.REC_STATE, 10)
    res.refs = _rows(rec, cl.REC_REF, 10)
    res.taus = _rows(rec, cl.REC_TAU, 3)
    res.applied = _rows(rec, cl.REC_APPLIED, 3)
    if su.nav_errors is not None:
        res.navs = _rows(rec, cl.REC_NAV, 10)
    if su.record_estimates:
        res.ratios = rec[:, cl.REC_RATIO:cl.REC_RATIO + 22].tolist()
    if su.controller.current_compensation:
        res.current_estimates = _rows(rec, cl.REC_CURRENT, 3)
    res.saturated_steps = out.saturated_steps


def _rows(rec: np.ndarray, first: int, width: int) -> list[tuple[float, ...]]:
    """Columns ``first ... first + width - 1`` of ``rec`` as one tuple per step: zipped from the
    columns' lists (contiguous copies), which is several times faster than a tuple per row list."""
    return list(zip(*np.ascontiguousarray(rec[:, first:first + width].T).tolist()))


def _params(p) -> list[float]:
    return [float(getattr(p, name)) for name in p.names()]


def fly(setups: list[RunSetup], record_first: bool = False, progress=None) -> tuple[list[BatchOutcome], float]:
    """Fly ``setups`` together; ``(outcomes, wall time [s])``. With ``progress``, blocks of 100 steps
    and ``progress(k, steps)`` for k = 0, 100, 200 ... as the harness's loop calls it."""
    wall0 = time.perf_counter()
    if not setups:
        return [], 0.0
    batch = Batch(setups, record_first, block_steps(len(setups)) if progress is None else 100)
    batch.run(progress)
    return batch.outcomes(), time.perf_counter() - wall0
