"""Saturated adaptive backstepping tracking controller (Rezazadegan et al. 2015; spec D, E).

One :class:`AdaptiveController` instance holds the 22 parameter estimates and advances them by one
forward-Euler adaptation step per :meth:`AdaptiveController.step`. Two torque laws:

* ``"unsaturated"``: part 1, eq. (13) in the linear-in-parameters form of spec D.3;
* ``"saturated"`` (default): part 2, spec D.5: ``tanh`` feedback, ``(u - tanh ue~)`` damping
  feedforward, the ``g(e) = e / tanh(e)`` factor on the z cross terms, and ``tanh(e)`` as the
  adaptation error signal.

Virtual-control time derivatives (spec E): the known part ``K`` by a central difference with step
``h`` along the known vector field (2 extra evaluations); the v/w partials ``P`` in closed form,
which is exact because the virtual controls are linear in v and w (``derivative_mode="central"``
does the spec's 7-evaluation version instead; both agree to ~1e-10).

Pure: no I/O, no clock. Same inputs, same outputs, bit for bit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from math import inf, isfinite
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from .allocation import ActuatorLayout, allocate
from .dynamics import params_row
from .law import step as tick
from .law import torque as law
from .law.numerics import PITCH_SINGULARITY_GUARD_RAD
from .params import STATE_NAMES, ConfigError, VehicleParams
from .virtual_controls import ErrorTerms, VirtualControlGains

#: the adaptive law's two torque laws (this module); ``CONTROLLER_KINDS`` adds the PID baseline
#: (autopilot/core/pid.py), which autopilot/core/controller_kinds.py builds
ADAPTIVE_KINDS = ("saturated", "unsaturated")
CONTROLLER_KINDS = ADAPTIVE_KINDS + ("pid",)

# Names of the 22 estimates, per channel, in regressor order (spec D.3).
SURGE_PARAMS = ("m11", "m22", "m33", "d11", "m66")
PITCH_PARAMS = ("m55", "m33-m11", "d55", "G", "m55*m11/m22", "m55*d22/m22", "m55*m11/m33", "m55*d33/m33", "m66")
YAW_PARAMS = ("m66", "m11-m22", "d66", "m66*m11/m22", "m66*d22/m22", "m66*m11/m33", "m66*d33/m33", "m11")


class ControllerInputError(ValueError):
    """The controller refuses its input (non-finite value, pitch at the singularity)."""


@dataclass(frozen=True)
class ControllerGains:
    """Controller gains (spec F). Units: d0 [m/s], c1, c2 [1/s], rho_* [1/s]; the rest dimensionless."""

    d0: float = 0.8  #: surge-error gain of ude [m/s], > 0
    d1: float = 0.4  #: yaw transformation gain, in (0, 1)
    d2: float = 0.4  #: pitch transformation gain, in (0, 1)
    c1: float = 2.0  #: z1 rate [1/s], > 0
    c2: float = 2.0  #: z2 rate [1/s], > 0
    rho_u: float = 5.0  #: surge feedback gain (paper rho1) [1/s], > 0
    rho_q: float = 5.0  #: pitch feedback gain (paper rho3) [1/s], > 0
    rho_r: float = 5.0  #: yaw feedback gain (paper rho2) [1/s], > 0
    gamma_a: float = 1e-3  #: adaptation gain: Gamma_i = gamma_a * theta_hat_i(0)^2, >= 0
    box_lo: float = 0.1  #: projection box lower bound, fraction of |theta_i|, > 0
    box_hi: float = 4.0  #: projection box upper bound, fraction of |theta_i|, > box_lo
    fd_step_s: float = 1e-4  #: central-difference step along the known vector field [s], > 0
    #: adaptation gain of the current estimate, Vh' = current_gain (p - pd) / W^2 [m^2/s^2], >= 0
    current_gain: float = 0.05
    #: the same gain while the navigation pre-filter runs, whose kinematic current is then the estimate's
    #: other part (docs/controller-current.md 3.6) [m^2/s^2], >= 0; 0: that kinematic estimate alone
    current_gain_filtered: float = 0.0
    current_max_mps: float = 1.0  #: projection radius of the current estimate [m/s], > 0
    #: dead zone on the adaptation error signal (same unit as the velocity errors), >= 0; 0 = off
    adapt_deadzone: float = 0.0
    #: leakage (sigma-modification) towards the nominal parameters [1/s], >= 0; 0 = off
    adapt_leakage: float = 0.0
    #: share of each axis' actuator capacity the part-2 feedback may use (actuator-aware levels), in (0, 1]
    feedback_share: float = 1.0
    #: bandwidth of the navigation pre-filter (autopilot/core/navfilter.py) [1/s], >= 0; 0 = off
    nav_filter_bw: float = 0.0
    #: latency of the navigation solution the controller compensates (navfilter.extrapolate) [s], >= 0; 0 = off
    nav_latency_s: float = 0.0
    #: the thrusters' first-order lag [s], >= 0, which the navigation pre-filter models (the forces
    #: that act trail the commands by it); 0 = the commands act at once
    actuator_lag_s: float = 0.0
    #: steering priority (actuator-aware only): share of the yaw / pitch capacity the hull's Munk
    #: moment may take while that axis saturates before the surge demand brakes, in (0, 1]
    steering_share: float = 0.3

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not isfinite(v):
                raise ConfigError(f"{f.name}: expected a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        for name in ("d0", "c1", "c2", "rho_u", "rho_q", "rho_r", "box_lo", "fd_step_s", "current_max_mps"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("d1", "d2"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ConfigError(f"{name}: must be in (0, 1), got {getattr(self, name)!r}")
        for name in ("gamma_a", "current_gain", "current_gain_filtered", "adapt_deadzone", "adapt_leakage", "nav_filter_bw",
                     "nav_latency_s", "actuator_lag_s"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        for name in ("feedback_share", "steering_share"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ConfigError(f"{name}: must be in (0, 1], got {getattr(self, name)!r}")
        if self.box_hi <= self.box_lo:
            raise ConfigError(f"box_hi: must be > box_lo ({self.box_lo}), got {self.box_hi!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "gains") -> "ControllerGains":
        """Build from a mapping; missing keys take the defaults, unknown keys are refused."""
        return settings_from_dict(cls, data, where, "gain")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @property
    def virtual(self) -> VirtualControlGains:
        return VirtualControlGains(self.d0, self.d1, self.d2, self.c1, self.c2)


def settings_from_dict(cls, data: Mapping[str, Any], where: str, noun: str):
    """The dataclass ``cls`` of numbers from a mapping (missing keys: the defaults); an unknown key or
    a bad value is refused, the message prefixed with ``where`` (``noun``: what a key is called)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown {noun} (expected one of {', '.join(sorted(names))})")
    try:
        return cls(**dict(data))
    except ConfigError as exc:
        raise ConfigError(f"{where}.{exc}") from None


def true_parameter_vectors(p: VehicleParams) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """The true (nominal) parameter vectors ``theta_u, theta_q, theta_r`` of spec D.3."""
    theta_u = (p.m11, p.m22, p.m33, p.d11, p.m66)
    theta_q = (
        p.m55, p.m33 - p.m11, p.d55, p.G,
        p.m55 * p.m11 / p.m22, p.m55 * p.d22 / p.m22, p.m55 * p.m11 / p.m33, p.m55 * p.d33 / p.m33, p.m66,
    )
    theta_r = (
        p.m66, p.m11 - p.m22, p.d66,
        p.m66 * p.m11 / p.m22, p.m66 * p.d22 / p.m22, p.m66 * p.m11 / p.m33, p.m66 * p.d33 / p.m33, p.m11,
    )
    return theta_u, theta_q, theta_r


class ReferenceSample(NamedTuple):
    """Reference state ``sd`` (10, same layout as the plant state) and its exact derivative ``sd_dot``."""

    sd: tuple[float, ...]
    sd_dot: tuple[float, ...]


class ControlOutput(NamedTuple):
    """One controller step: body force/moments and the error terms it was computed from."""

    tau_u: float  #: surge force [N]
    tau_q: float  #: pitch moment [N m]
    tau_r: float  #: yaw moment [N m]
    errors: ErrorTerms
    ue_tilde: float  #: surge velocity error minus its virtual control [m/s]
    qe_tilde: float  #: pitch rate error minus its virtual control [rad/s]
    re_tilde: float  #: yaw rate error minus its virtual control [rad/s]


class _Channel:
    """One torque channel's estimates, projection box and adaptation gains (spec D.4): a view of
    the controller's arrays of 22 (slice ``j0:j1``), which the compiled law reads and writes."""

    __slots__ = ("names", "nominal", "_ctrl", "_j0", "_j1")

    def __init__(self, names, ctrl: "AdaptiveController", j0: int, j1: int):
        self.names, self._ctrl, self._j0, self._j1 = names, ctrl, j0, j1
        self.nominal = tuple(ctrl._nominal[j0:j1].tolist())

    @property
    def theta_hat(self) -> list[float]:
        return self._ctrl._est[self._j0:self._j1].tolist()

    @theta_hat.setter
    def theta_hat(self, values: Sequence[float]) -> None:
        self._ctrl._est[self._j0:self._j1] = values

    @property
    def lo(self) -> list[float]:
        return self._ctrl._lo[self._j0:self._j1].tolist()

    @property
    def hi(self) -> list[float]:
        return self._ctrl._hi[self._j0:self._j1].tolist()

    @property
    def gamma(self) -> list[float]:
        return self._ctrl._gamma[self._j0:self._j1].tolist()

    def adapt(self, Y: Sequence[float], error: float, dt: float) -> bool:
        """One Euler step of ``theta_hat' = Proj(-Gamma Y error)`` for the regressor ``Y`` of this
        channel; True if the projection acted."""
        c, j0, j1 = self._ctrl, self._j0, self._j1
        full = np.zeros(22)
        full[j0:j1] = Y
        return law.adapt(c._est, c._lo, c._hi, c._gamma, c._nominal, full, j0, j1, error, dt, c.gains.adapt_leakage)


def projection_box(true_values: Sequence[float], gains: "ControllerGains") -> tuple[list[float], list[float]]:
    """The box ``[lo, hi]`` of each estimate: ``box_lo .. box_hi`` times ``|theta|``, sign kept."""
    lo, hi = [], []
    for t in true_values:
        a, b = gains.box_lo * abs(t), gains.box_hi * abs(t)
        lo.append(a if t > 0 else -b)
        hi.append(b if t > 0 else -a)
    return lo, hi


class AdaptiveController:
    """The adaptive tracking controller for the underactuated 5-DOF AUV.

    Parameters
    ----------
    nominal:
        What the autopilot believes about the vehicle; sets the projection boxes, and the initial
        estimates ``estimate_factor * theta`` (sign kept) unless ``initial_estimates`` is given.
    gains:
        :class:`ControllerGains` (spec F defaults).
    kind:
        ``"saturated"`` (part 2, default) or ``"unsaturated"`` (part 1).
    estimate_factor:
        Initial estimate as a fraction of the nominal value (paper: 0.4).
    derivative_mode:
        ``"fast"`` (3 virtual-control evaluations, closed-form v/w partials) or ``"central"``
        (spec E: 7 evaluations, central differences in v and w too).
    current_compensation:
        Adapt an estimate of the NED ocean current inside the backstepping design
        (docs/controller-current.md); off: the paper's controller, bit for bit.
    actuators:
        The actuator layout (actuator-aware control). Given, the part-2 feedback of each axis
        saturates at ``gains.feedback_share`` of the axis' capacity, and a channel the allocation
        cannot reproduce does not adapt that step (anti-windup: the estimates are frozen); ``None``:
        the paper's levels and no freeze.
    """

    def __init__(
        self,
        nominal: VehicleParams,
        gains: ControllerGains | None = None,
        kind: str = "saturated",
        estimate_factor: float = 0.4,
        initial_estimates: Sequence[Sequence[float]] | None = None,
        derivative_mode: str = "fast",
        current_compensation: bool = False,
        actuators: ActuatorLayout | None = None,
    ):
        if kind not in ADAPTIVE_KINDS:
            raise ConfigError(f"controller: expected one of {', '.join(ADAPTIVE_KINDS)}, got {kind!r}")
        if derivative_mode not in ("fast", "central"):
            raise ConfigError(f"derivative_mode: expected 'fast' or 'central', got {derivative_mode!r}")
        if not (isfinite(estimate_factor) and estimate_factor > 0):
            raise ConfigError(f"estimate_factor: must be a finite number > 0, got {estimate_factor!r}")
        self.nominal = nominal
        self.gains = gains or ControllerGains()
        self.kind = kind
        self.saturated = kind == "saturated"
        self.derivative_mode = derivative_mode
        truth = true_parameter_vectors(nominal)
        if initial_estimates is None:
            initial_estimates = [[estimate_factor * t for t in vec] for vec in truth]
        names = (SURGE_PARAMS, PITCH_PARAMS, YAW_PARAMS)
        self._true = truth
        self._init_estimates(names, truth, initial_estimates)
        self.projection_active = False
        self.current_compensation = bool(current_compensation)
        self.actuators = actuators
        self.capacity = None if actuators is None else tuple(actuators.capacity())
        if self.capacity is not None and not all(c > 0 for c in self.capacity):
            raise ConfigError(f"actuators: every axis needs some capacity, got (tau_u, tau_q, tau_r) = {self.capacity}")
        self.feedback_levels = self._feedback_levels()
        self.frozen_steps = 0  #: steps at which some channel's adaptation was frozen (demand beyond capacity)
        self.steering_priority_steps = 0  #: steps at which the surge demand braked for steering authority
        #: the navigation pre-filter runs (``gains.nav_filter_bw > 0``; autopilot/core/navfilter.py)
        self.nav_filter_on = self.gains.nav_filter_bw > 0.0
        self._last_allocation = None     # (demand, surge speed, AllocationResult) of the last step
        self.gains_row = self._gains_row()  #: the compiled law's gains row (law.torque G_* columns)
        self._nom_row = params_row(nominal)
        #: what persists between ticks (law.step MEM_*: pre-filter, applied torques, current estimate)
        self._mem = np.zeros(tick.N_MEM)
        # work arrays of the compiled step (one controller, one thread)
        self._Y, self._sig, self._terms = np.empty(22), np.empty(3), np.empty(law.N_TERMS)
        self._cur_rate, self._s, self._out = np.zeros(3), np.empty(10), np.zeros(14)
        self._frozen, self._achieved = np.zeros(3), np.zeros(3)
        self._linear = _linear_arrays(actuators)
        #: the tick is one compiled call (law.step.controller_tick) unless a solver may be needed
        self._one_call = actuators is None or self._linear is not None
        self._flags = np.zeros(3)
        self._alloc = self._linear if self._linear is not None else _no_layout()

    def _init_estimates(self, names, truth, initial_estimates) -> None:
        """The 22 estimates in one array (regressor order), their boxes, gains and nominal values."""
        init = [float(v) for vec in initial_estimates for v in vec]
        if len(init) != 22:
            raise ConfigError(f"initial estimates: expected 5 + 9 + 8 values, got {len(init)}")
        self._est = np.array(init)
        boxes = [projection_box(t, self.gains) for t in truth]
        for n, t, vec, (lo, hi) in zip(names, truth, initial_estimates, boxes):
            for name, th, a, b in zip(n, vec, lo, hi):
                if not a <= th <= b:
                    raise ConfigError(f"initial estimate {name}={th!r} outside its projection box [{a}, {b}]")
        gamma = [self.gains.gamma_a * th * th for th in init]
        self._lo = np.array([v for lo, _ in boxes for v in lo])
        self._hi = np.array([v for _, hi in boxes for v in hi])
        self._gamma = np.array(gamma)
        self._nominal = np.array([v for vec in truth for v in vec])
        self.surge, self.pitch, self.yaw = (_Channel(n, self, j0, j1) for n, (j0, j1) in zip(names, law.CHANNELS))

    def _gains_row(self) -> np.ndarray:
        """The gains as the compiled law reads them (``law.torque.G_*`` columns)."""
        return gains_row(self.gains, self.saturated, self.feedback_levels, self.capacity,
                         self.derivative_mode == "central", self.current_compensation, self._current_gain())

    def _feedback_levels(self) -> tuple[float, float, float]:
        """Scale ``k`` of the part-2 feedback ``k tanh(e / k)`` per channel [m/s, rad/s, rad/s].

        The feedback force is at most ``m_hat * rho * k``. With actuators, ``k`` is lowered from the
        paper's 1 where ``m_hat(0) * rho`` (the initial inertia estimate) would ask for more than
        ``feedback_share`` of the axis capacity; it is never raised above 1, so a vehicle whose
        feedback fits its actuators flies the paper's law. Without actuators, ``k = 1``.
        """
        if self.capacity is None:
            return (1.0, 1.0, 1.0)
        g = self.gains
        masses = (self.surge.theta_hat[0], self.pitch.theta_hat[0], self.yaw.theta_hat[0])  # m11, m55, m66
        rhos = (g.rho_u, g.rho_q, g.rho_r)
        return tuple(min(1.0, g.feedback_share * c / (rho * abs(m)))
                     for c, rho, m in zip(self.capacity, rhos, masses))  # type: ignore[return-value]

    # ----------------------------------------------------------------------------------------------
    def estimates(self) -> dict[str, tuple[float, ...]]:
        """Current estimates per channel: ``{"surge": (...5), "pitch": (...9), "yaw": (...8)}``."""
        return {"surge": tuple(self.surge.theta_hat), "pitch": tuple(self.pitch.theta_hat),
                "yaw": tuple(self.yaw.theta_hat)}

    def estimate_lists(self) -> tuple[list[float], list[float], list[float]]:
        """The surge, pitch and yaw estimates as new lists, from one copy of the 22 (a snapshot another
        thread may keep: the controller never changes a list it has handed out)."""
        e = self._est.tolist()
        (a, b), (c, d), (f, g) = law.CHANNELS
        return e[a:b], e[c:d], e[f:g]

    def estimate_ratios(self) -> list[float]:
        """All 22 ``theta_hat / theta_nominal`` ratios (surge, pitch, yaw order)."""
        return (self._est / self._nominal).tolist()

    # ----------------------------------------------------------------------------------------------
    def step(self, state: Sequence[float], ref: ReferenceSample, dt: float) -> ControlOutput:
        """Torques for the measured ``state`` and reference ``ref``; then one adaptation step of ``dt`` [s].

        Raises :class:`ControllerInputError` on a non-finite input or a pitch beyond
        ``PITCH_SINGULARITY_GUARD_RAD``; the estimates are left untouched in that case.
        """
        meas, sd, sdd = _inputs(state, ref)
        out = self._out
        if self._one_call:
            status = tick.controller_tick(meas, sd, sdd, dt, self.gains_row, self._nom_row, self._est, self._lo,
                                          self._hi, self._gamma, self._nominal, self._mem, self._Y, self._sig,
                                          self._terms, self._cur_rate, self._s, out, self.actuators is not None,
                                          *self._alloc, self._achieved, self._frozen, self._flags)
        else:
            status = tick.controller_begin(meas, sd, sdd, dt, self.gains_row, self._nom_row, self._est,
                                           self._nominal, self._mem, self._Y, self._sig, self._terms,
                                           self._cur_rate, self._s, out)
        if status != law.OK and status != tick.NEEDS_SOLVER:
            raise _refusal(status, state if status == law.BAD_INPUT else self._s.tolist(), ref, out[:3].tolist())
        t = self._terms.tolist()
        result = ControlOutput(out[0].item(), out[1].item(), out[2].item(), ErrorTerms._make(t[:19]),
                               t[19], t[20], t[21])
        if dt > 0.0:
            if status == tick.NEEDS_SOLVER or not self._one_call:
                self._allocate_and_adapt(result, self._s[5].item(), out[3] != 0.0, dt)
            else:
                flags = self._flags.tolist()
                self.projection_active = flags[tick.FLAG_CLIPPED] != 0.0
                self.frozen_steps += flags[tick.FLAG_FROZEN] != 0.0
                self.steering_priority_steps += flags[tick.FLAG_BRAKED] != 0.0
        return result

    def _allocate_and_adapt(self, out: ControlOutput, u: float, braked: bool, dt: float) -> None:
        """The tick's second half: what the actuators produce of the demand (compiled where the
        layout has a closed form), the freeze of the channels they cannot reproduce, the adaptation."""
        demand = (out.tau_u, out.tau_q, out.tau_r)
        achieved, frozen = self._achieved, self._frozen
        solved = produce_and_freeze(self.actuators, self._linear, demand, u, self._out[:3], achieved, frozen)
        if solved is not None:
            self._last_allocation = (demand, u, solved)
        if braked:  # the surge law's torque was overridden: its gradient no longer describes tau_u
            frozen[0] = 1.0
            self.steering_priority_steps += 1
        clipped, any_frozen = tick.controller_finish(self._est, self._lo, self._hi, self._gamma, self._nominal,
                                                     self._Y, self._sig, frozen, dt, self.gains_row, self._mem,
                                                     self._cur_rate, achieved)
        self.projection_active = clipped
        self.frozen_steps += any_frozen

    @property
    def current_ned(self) -> tuple[float, float, float]:
        """The current estimate the design uses [m/s], NED (zeros without current compensation)."""
        m = self._mem
        return (m[tick.MEM_CNED].item(), m[tick.MEM_CNED + 1].item(), m[tick.MEM_CNED + 2].item())

    @current_ned.setter
    def current_ned(self, value: Sequence[float]) -> None:
        """Set the estimate the next evaluation uses (a known current, in tests and analyses);
        the next adaptation step recomputes it from its parts."""
        self._mem[tick.MEM_CNED:tick.MEM_CNED + 3] = value

    def allocation_for(self, layout: ActuatorLayout, demand: Sequence[float], u: float):
        """The allocation this step already made of ``demand`` [N, N m, N m] at surge speed ``u``
        [m/s] on ``layout`` (the very object the controller holds), so that the caller need not
        allocate the same demand again; None when the step made none for exactly these inputs
        (not actuator-aware, another layout, or a navigation pre-filter changed ``u``)."""
        last = self._last_allocation
        if last is not None and layout is self.actuators and last[0] == tuple(demand) and last[1] == u:
            return last[2]
        return None

    def current_rate(self, state: Sequence[float], ref: "ReferenceSample") -> tuple[float, float, float]:
        """``Vh' = Proj(current_gain (p - pd) / (1 + |p - pd|^2))`` [m/s^2] (docs/controller-current.md)."""
        c = self.current_ned
        return law.current_estimate_rate(c[0], c[1], c[2], state[0] - ref.sd[0], state[1] - ref.sd[1],
                                         state[2] - ref.sd[2], self._current_gain(), self.gains.current_max_mps)

    def _current_gain(self) -> float:
        """The integral part's gain: ``current_gain``, or ``current_gain_filtered`` with the pre-filter."""
        return self.gains.current_gain_filtered if self.gains.nav_filter_bw > 0.0 else self.gains.current_gain

    def evaluate(self, state: Sequence[float], ref: ReferenceSample):
        """Torques and regressors ``(Y_u, Y_q, Y_r)`` without adapting (pure in the estimates)."""
        out = self._evaluate(state, ref)
        Y = self._Y.tolist()
        return out, (tuple(Y[0:5]), tuple(Y[5:14]), tuple(Y[14:22]))

    def _evaluate(self, state: Sequence[float], ref: ReferenceSample) -> ControlOutput:
        """The compiled law's torques at ``state`` (as given: no pre-filter), pure in the estimates;
        its regressors are left in the work arrays."""
        s, sd, sdd = _inputs(state, ref)
        cur = self._mem[tick.MEM_CNED:tick.MEM_CNED + 3]
        status, tau_u, tau_q, tau_r = law.controller_eval(s, sd, sdd, self.gains_row, self._est, cur, self._Y,
                                                          self._sig, self._terms, self._cur_rate)
        if status != law.OK:
            raise _refusal(status, state, ref, (tau_u, tau_q, tau_r))
        t = self._terms.tolist()
        return ControlOutput(tau_u, tau_q, tau_r, ErrorTerms._make(t[:19]), t[19], t[20], t[21])


def _no_layout() -> tuple[np.ndarray, ...]:
    """The allocation arrays controller_tick is given without actuators (typed as a layout's, never read)."""
    return np.zeros((0, 3)), np.zeros((6, 0)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64)


def produce_and_freeze(actuators: ActuatorLayout | None, linear, demand: tuple[float, float, float], u: float,
                       demand_row: np.ndarray, achieved: np.ndarray, frozen: np.ndarray):
    """The second half of a two-call tick, shared by both controller kinds: ``achieved`` = what the
    actuators produce of ``demand`` (all of it without actuators; the compiled closed form where
    ``linear`` has one, else the active-set solver at surge speed ``u`` [m/s]) and ``frozen`` = the
    channels they cannot reproduce (``demand_row``: the demand as the compiled freeze reads it).
    Returns the solver's :class:`AllocationResult` when it decided, else None."""
    if actuators is None:
        achieved[:] = demand
        frozen[:] = 0.0
        return None
    solved = None
    how = tick.ALLOC_SOLVER if linear is None else tick.allocate_decoupled(*demand, *linear, achieved)
    if how == tick.ALLOC_SOLVER:
        solved = allocate(actuators, demand, u)
        achieved[:] = solved.achieved
    tick.freeze_flags(demand_row, achieved, frozen)
    return solved


def _linear_arrays(layout: ActuatorLayout | None):
    """``(K, B, lo, hi, axis)`` of a fin-less layout's linear allocation, for the compiled float
    paths; None without a layout or for one with fins (the Python solver allocates those)."""
    lin = None if layout is None else layout._linear
    return None if lin is None else lin.arrays


def _inputs(state: Sequence[float], ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _vector(state, "state"), _vector(ref.sd, "reference"), _vector(ref.sd_dot, "reference rate")


def gains_row(gains: ControllerGains, saturated: bool = True, levels=(1.0, 1.0, 1.0), capacity=None,
              central: bool = False, current: bool = False, current_gain: float | None = None) -> np.ndarray:
    """The gains row of the compiled law (``law.torque.G_*``): ``levels`` the part-2 feedback levels,
    ``capacity`` the axes' capacity (N, N m, N m; None: unlimited), ``central`` the 7-evaluation
    derivatives, ``current`` current compensation with the integral gain ``current_gain``."""
    g = gains
    cap = capacity if capacity is not None else (inf,) * 3
    levels = tuple(levels)
    return np.array([g.d0, g.d1, g.d2, g.c1, g.c2, g.rho_u, g.rho_q, g.rho_r, g.fd_step_s, g.adapt_deadzone,
                     g.adapt_leakage, 1.0 if saturated else 0.0, 0.0 if levels == (1.0, 1.0, 1.0) else 1.0,
                     *levels, cap[1], cap[2], 1.0 if central else 0.0, 1.0 if current else 0.0,
                     g.current_gain if current_gain is None else current_gain, g.current_max_mps,
                     0.0 if capacity is None else 1.0, g.steering_share, g.nav_filter_bw, g.nav_latency_s,
                     g.actuator_lag_s])


def virtual_control_derivatives(state: Sequence[float], ref: ReferenceSample, gains: ControllerGains | None = None,
                                mode: str = "fast") -> tuple[float, ...]:
    """``(K_u, K_r, K_q, P_v,r, P_w,r, P_v,q, P_w,q)`` of spec D.2 / E at ``state`` and ``ref``, as the
    controller computes them (no current estimate): ``K`` along the known vector field by a central
    difference of step ``gains.fd_step_s``; ``P`` closed form (``"fast"``) or central differences."""
    row = gains_row(gains or ControllerGains(), central=mode == "central")
    zeros = np.zeros(3)
    return law.virtual_control_derivatives(_vector(state, "state"), _vector(ref.sd, "reference"),
                                           _vector(ref.sd_dot, "reference rate"), row, zeros, zeros)


def _vector(values: Sequence[float], what: str) -> np.ndarray:
    """``values`` as the float64 vector of 10 the compiled law reads."""
    if len(values) != 10:
        raise ControllerInputError(f"{what}: expected 10 values, got {len(values)}")
    try:
        return np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ControllerInputError(f"{what}: not 10 numbers ({exc})") from None


def _refusal(status: int, state, ref: ReferenceSample, tau) -> ControllerInputError:
    """The error for a status code of :func:`law.controller_eval`, worded for the operator."""
    if status == law.BAD_INPUT:
        for values, what in ((state, "state"), (ref.sd, "reference"), (ref.sd_dot, "reference rate")):
            _checked(values, what)
    if status == law.PITCH_GUARD:
        for name, val in (("pitch", state[3]), ("reference pitch", ref.sd[3])):
            if abs(val) > PITCH_SINGULARITY_GUARD_RAD:
                return ControllerInputError(
                    f"{name} {val:.3f} rad is beyond the singularity guard +-{PITCH_SINGULARITY_GUARD_RAD} rad")
    return ControllerInputError(f"non-finite torque {tuple(tau)} from a finite input")


def _checked(values: Sequence[float], what: str) -> tuple[float, ...]:
    vals = tuple(values)
    if len(vals) != 10:
        raise ControllerInputError(f"{what}: expected 10 values, got {len(vals)}")
    if not isfinite(sum(vals)):  # one check on the fast path; find the culprit only on failure
        for name, val in zip(STATE_NAMES, vals):
            if not isfinite(val):
                raise ControllerInputError(f"{what}.{name} is not finite ({val!r})")
        raise ControllerInputError(f"{what}: values too large ({vals!r})")
    return vals
