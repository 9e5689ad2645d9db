"""Control allocation: the controller's (tau_u, tau_q, tau_r) -> per-actuator commands, and back.

Pure core: no I/O, no clocks; deterministic (same inputs, same outputs, bit for bit).

Body frame (SNAME): x forward, y starboard, z down, origin at the centre of the model's
equations of motion. A generalized force is the 6-vector ``(X, Y, Z, K, M, N)`` [N, N, N, N m,
N m, N m]; the controller commands ``tau_u = X``, ``tau_q = M``, ``tau_r = N`` and the vehicle is
underactuated in sway and heave, so the allocation asks for ``Y = Z = K = 0``.

Actuators (:class:`ActuatorLayout`, built from a plain mapping by :meth:`ActuatorLayout.from_dict`;
``autopilot/vehicle_files.py`` reads it from YAML):

* a thruster ``i`` at position ``r_i`` [m] pushing along unit ``d_i`` with thrust
  ``f_i`` in ``[min_thrust, max_thrust]`` [N] contributes ``f_i (d_i, r_i x d_i)``;
* an (optional) fin at ``r_j`` with lift direction ``l_j`` (unit, per positive deflection),
  ``lift_coefficient`` ``c_j`` [N / (rad (m/s)^2)] and deflection ``delta_j`` in
  ``[-max_angle, max_angle]`` [rad] contributes ``c_j u|u| delta_j (l_j, r_j x l_j)``; fins are
  useless at ``u = 0``, so :func:`allocate` takes the surge speed ``u`` [m/s].

:func:`allocate` solves the box-constrained weighted least-squares problem

    minimise  || W (B(u) a - (tau_u, 0, 0, 0, tau_q, tau_r)) ||^2  over  lo <= a <= hi

(``a`` stacks thrusts and fin angles, ``W = diag(weights)``; a 1e-14 relative Tikhonov term
picks the smallest normalised commands among equal solutions) with an exact active-set method.
Hence **inside the limits** the demand is reproduced exactly (to rounding) with no sway, heave
or roll force; **outside**, the result is the feasible command closest to the demand in the
weighted norm: the default weights (sway, heave, roll 10; surge, pitch, yaw 1) keep the
unactuated axes at zero first. For the default layout, whose three axes use disjoint actuator
sets (the main thruster for surge, the vertical pair for pitch, the lateral pair for yaw), every
axis saturates independently at its capacity, ``achieved = clip(demand, -capacity, +capacity)``,
and the other axes are unaffected. Such a *decoupled* layout (detected once per layout,
:func:`_decoupled_groups`) is solved in closed form in plain floats, saturated or not; any other
layout's saturated demands go to the active-set solver. The result reports the achieved forces, the loss
``demanded - achieved`` and which actuators sit at a limit.

:func:`achieved_wrench` is the inverse (commands -> body forces/moments) used by the
software-in-the-loop bridge to apply received commands to the plant.

The default layout (:func:`default_layout`) is for the paper's vehicle (length 5.56 m): stern
main thruster (+-12 kN) for surge, a vertical pair at x = +-2.3 m (+-2 kN each: +-9.2 kN m of
pure pitch moment) and a lateral pair at x = +-2.0 m (+-4 kN each: +-16 kN m of pure yaw moment),
sized so the saturated controller's peaks (surge ~10 kN, pitch ~6 kN m, yaw ~13 kN m) fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .law import allocation as law_allocation
from .params import ConfigError, _finite_number

#: Names of the 6 generalized force components, and the weights' keys.
WRENCH_NAMES: tuple[str, ...] = ("X", "Y", "Z", "K", "M", "N")
WEIGHT_KEYS: tuple[str, ...] = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: The default weights, in the order of WEIGHT_KEYS: sway, heave and roll weigh 10, so the
#: unactuated axes are held at zero before the commanded ones.
DEFAULT_WEIGHTS: tuple[float, ...] = (1.0, 10.0, 10.0, 10.0, 1.0, 1.0)
#: Rows of the 6-vector the controller commands: tau_u = X, tau_q = M, tau_r = N.
TAU_ROWS: tuple[int, int, int] = (0, 4, 5)


def _vec3(value: Any, key: str) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3:
        raise ConfigError(f"{key}: expected a list of 3 numbers [x, y, z]")
    return tuple(_finite_number(v, f"{key}[{i}]") for i, v in enumerate(value))  # type: ignore[return-value]


def _unit(value: Any, key: str) -> tuple[float, float, float]:
    v = _vec3(value, key)
    n = math.sqrt(sum(c * c for c in v))
    if n < 1e-9:
        raise ConfigError(f"{key}: must be a non-zero vector")
    return (v[0] / n, v[1] / n, v[2] / n)


def _check_keys(data: Any, where: str, required: Sequence[str], optional: Sequence[str] = ()) -> None:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    allowed = tuple(required) + tuple(optional)
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{where}.{k}: unknown key (expected one of {', '.join(allowed)})")
    for k in required:
        if k not in data:
            raise ConfigError(f"{where}.{k}: missing key")


def _cross(r: Sequence[float], d: Sequence[float]) -> tuple[float, float, float]:
    return (r[1] * d[2] - r[2] * d[1], r[2] * d[0] - r[0] * d[2], r[0] * d[1] - r[1] * d[0])


@dataclass(frozen=True)
class Thruster:
    name: str
    position: tuple[float, float, float]  #: [m], body frame
    direction: tuple[float, float, float]  #: unit vector of positive thrust, body frame
    min_thrust: float  #: [N] (negative = reverse thrust available)
    max_thrust: float  #: [N]

    def column(self) -> tuple[float, ...]:
        return tuple(self.direction) + _cross(self.position, self.direction)

    @classmethod
    def from_dict(cls, data: Any, where: str) -> "Thruster":
        _check_keys(data, where, ("name", "position", "direction", "min_thrust", "max_thrust"))
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name: expected a non-empty string")
        lo = _finite_number(data["min_thrust"], f"{where}.min_thrust")
        hi = _finite_number(data["max_thrust"], f"{where}.max_thrust")
        if lo > hi:
            raise ConfigError(f"{where}.max_thrust: must be >= min_thrust ({lo}), got {hi}")
        return cls(name, _vec3(data["position"], f"{where}.position"), _unit(data["direction"], f"{where}.direction"),
                   lo, hi)

    def to_dict(self) -> dict:
        return {"name": self.name, "position": list(self.position), "direction": list(self.direction),
                "min_thrust": self.min_thrust, "max_thrust": self.max_thrust}


@dataclass(frozen=True)
class Fin:
    name: str
    position: tuple[float, float, float]  #: [m] centre of pressure, body frame
    lift_direction: tuple[float, float, float]  #: unit vector of the force for a positive deflection
    lift_coefficient: float  #: [N / (rad (m/s)^2)]
    max_angle: float  #: [rad], symmetric travel

    def column(self, u: float) -> tuple[float, ...]:
        k = self.lift_coefficient * u * abs(u)
        return tuple(k * c for c in tuple(self.lift_direction) + _cross(self.position, self.lift_direction))

    @classmethod
    def from_dict(cls, data: Any, where: str) -> "Fin":
        _check_keys(data, where, ("name", "position", "lift_direction", "lift_coefficient", "max_angle"))
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name: expected a non-empty string")
        c = _finite_number(data["lift_coefficient"], f"{where}.lift_coefficient")
        if c <= 0:
            raise ConfigError(f"{where}.lift_coefficient: must be > 0, got {c}")
        a = _finite_number(data["max_angle"], f"{where}.max_angle")
        if not 0 < a <= 1.0:
            raise ConfigError(f"{where}.max_angle: must be in (0, 1] rad, got {a}")
        return cls(name, _vec3(data["position"], f"{where}.position"),
                   _unit(data["lift_direction"], f"{where}.lift_direction"), c, a)

    def to_dict(self) -> dict:
        return {"name": self.name, "position": list(self.position), "lift_direction": list(self.lift_direction),
                "lift_coefficient": self.lift_coefficient, "max_angle": self.max_angle}


@dataclass(frozen=True)
class ActuatorLayout:
    """Thrusters (in command-slot order), optional fins, and the allocation weights.

    A fin-less layout carries its allocation's fast path, computed once when it is made (derived
    from the fields, so neither compared nor shown): the allocation of every tick reuses it."""

    thrusters: tuple[Thruster, ...]
    fins: tuple[Fin, ...] = ()
    weights: tuple[float, ...] = DEFAULT_WEIGHTS
    _linear: "_Linear | None" = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        names = [a.name for a in self.thrusters] + [f.name for f in self.fins]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ConfigError(f"actuators: duplicate actuator name {dup!r}")
        if not names:
            raise ConfigError("actuators.thrusters: at least one actuator is needed")
        if len(self.weights) != 6 or any(w < 0 or not math.isfinite(w) for w in self.weights):
            raise ConfigError("actuators.weights: six finite weights >= 0 are needed")
        # the layout must be able to produce surge force, pitch and yaw moments (at 1 m/s for fins)
        B = self.effectiveness(1.0)
        for row, axis in zip(TAU_ROWS, ("surge", "pitch", "yaw")):
            if not np.any(np.abs(B[row]) > 1e-9):
                raise ConfigError(f"actuators: the layout produces no {axis} {'force' if axis == 'surge' else 'moment'}")
            if self.weights[row] <= 0:
                raise ConfigError(f"actuators.weights.{axis}: must be > 0 (it is a controlled axis)")
        # fins make B depend on the speed: no fixed linear map then
        object.__setattr__(self, "_linear", None if self.fins else _Linear(self))

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    @property
    def n_fins(self) -> int:
        return len(self.fins)

    def effectiveness(self, u: float = 0.0) -> np.ndarray:
        """The 6 x (n_thrusters + n_fins) matrix B(u): wrench = B(u) @ commands."""
        cols = [t.column() for t in self.thrusters] + [f.column(u) for f in self.fins]
        return np.array(cols, dtype=float).T.reshape(6, len(cols))

    def lower(self) -> np.ndarray:
        return np.array([t.min_thrust for t in self.thrusters] + [-f.max_angle for f in self.fins], dtype=float)

    def upper(self) -> np.ndarray:
        return np.array([t.max_thrust for t in self.thrusters] + [f.max_angle for f in self.fins], dtype=float)

    def capacity(self, u: float = 0.0) -> tuple[float, float, float]:
        """Largest |tau_u|, |tau_q|, |tau_r| reachable on each axis alone (others and Y, Z, K zero)."""
        caps = []
        for i, row in enumerate(TAU_ROWS):
            tau = [0.0, 0.0, 0.0]
            tau[i] = 1e12
            r = allocate(self, tau, u)
            caps.append(abs(r.achieved[i]))
        return tuple(caps)  # type: ignore[return-value]

    @classmethod
    def from_dict(cls, data: Any, where: str = "actuators") -> "ActuatorLayout":
        """Build from a mapping ``{thrusters: [...], fins: [...], weights: {...}}``; errors name the key."""
        _check_keys(data, where, ("thrusters",), ("fins", "weights"))
        thr = data["thrusters"]
        if not isinstance(thr, Sequence) or isinstance(thr, (str, bytes)):
            raise ConfigError(f"{where}.thrusters: expected a list")
        fins = data.get("fins", []) or []
        if not isinstance(fins, Sequence) or isinstance(fins, (str, bytes)):
            raise ConfigError(f"{where}.fins: expected a list")
        weights = dict(zip(WEIGHT_KEYS, DEFAULT_WEIGHTS))
        w = data.get("weights", {}) or {}
        _check_keys(w, f"{where}.weights", (), WEIGHT_KEYS)
        for k, v in w.items():
            val = _finite_number(v, f"{where}.weights.{k}")
            if val < 0:
                raise ConfigError(f"{where}.weights.{k}: must be >= 0, got {val}")
            weights[k] = val
        try:
            return cls(tuple(Thruster.from_dict(t, f"{where}.thrusters[{i}]") for i, t in enumerate(thr)),
                       tuple(Fin.from_dict(f, f"{where}.fins[{i}]") for i, f in enumerate(fins)),
                       tuple(weights[k] for k in WEIGHT_KEYS))
        except ConfigError as exc:
            msg = str(exc)
            if msg.startswith("actuators") and where != "actuators":
                msg = where + msg[len("actuators"):]
            raise ConfigError(msg) from None

    def to_dict(self) -> dict:
        return {"thrusters": [t.to_dict() for t in self.thrusters], "fins": [f.to_dict() for f in self.fins],
                "weights": dict(zip(WEIGHT_KEYS, self.weights))}


def default_layout(length: float = 5.56) -> ActuatorLayout:
    """The default layout for the paper's vehicle (see module docstring); positions scale with length."""
    s = length / 5.56
    return ActuatorLayout(thrusters=(
        Thruster("main", (-2.78 * s, 0.0, 0.0), (1.0, 0.0, 0.0), -12000.0, 12000.0),
        Thruster("bow_vertical", (2.3 * s, 0.0, 0.0), (0.0, 0.0, 1.0), -2000.0, 2000.0),
        Thruster("stern_vertical", (-2.3 * s, 0.0, 0.0), (0.0, 0.0, 1.0), -2000.0, 2000.0),
        Thruster("bow_lateral", (2.0 * s, 0.0, 0.0), (0.0, 1.0, 0.0), -4000.0, 4000.0),
        Thruster("stern_lateral", (-2.0 * s, 0.0, 0.0), (0.0, 1.0, 0.0), -4000.0, 4000.0),
    ))


@dataclass(frozen=True)
class AllocationResult:
    thrust: tuple[float, ...]  #: [N] per thruster, layout order
    fin_angle: tuple[float, ...]  #: [rad] per fin
    demanded: tuple[float, float, float]  #: (tau_u, tau_q, tau_r)
    achieved: tuple[float, float, float]  #: (X, M, N) the commands produce
    achieved_wrench: tuple[float, ...]  #: (X, Y, Z, K, M, N)
    loss: tuple[float, float, float]  #: demanded - achieved
    saturated: bool  #: the demand was not reproduced (loss beyond rounding)
    at_limit: tuple[str, ...] = field(default=())  #: names of actuators at a limit


def _box_lsq(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min ||A x - b||^2 s.t. lo <= x <= hi, A full column rank: primal active-set method."""
    n = A.shape[1]
    x = np.clip(np.zeros(n), lo, hi)
    fixed = np.zeros(n, dtype=bool)
    for _ in range(20 * n + 50):
        free = ~fixed
        z = x.copy()
        if free.any():
            rhs = b - A[:, fixed] @ x[fixed]
            z[free] = np.linalg.lstsq(A[:, free], rhs, rcond=None)[0]
        bad = free & ((z < lo) | (z > hi))
        if bad.any():
            # move from x toward z until the first bound is hit; fix that variable there
            step = z - x
            alpha = 1.0
            block = -1
            for i in np.flatnonzero(bad):
                bound = lo[i] if z[i] < lo[i] else hi[i]
                a = (bound - x[i]) / step[i] if step[i] != 0 else 0.0
                a = min(max(a, 0.0), 1.0)
                if a < alpha:
                    alpha, block = a, i
            x = np.clip(x + alpha * step, lo, hi)
            if block < 0:
                block = int(np.flatnonzero(bad)[0])
            x[block] = lo[block] if z[block] < lo[block] else hi[block]
            fixed[block] = True
            continue
        x = z
        if not fixed.any():
            break
        g = A.T @ (A @ x - b)  # gradient; optimal when no fixed variable wants to move inward
        mult = np.where(x <= lo, g, -g)
        mult[~fixed] = np.inf
        i = int(np.argmin(mult))
        scale = 1e-12 * (1.0 + float(np.max(np.abs(A.T @ b))))
        if mult[i] >= -scale:
            break
        fixed[i] = False
    return np.clip(x, lo, hi)


class _Linear:
    """Precomputed pieces of a fin-less layout (B does not depend on u): the unconstrained solution
    is linear in tau, ``cmd = K @ tau``, and the wrench is ``B @ cmd``; both in plain floats, which
    beat numpy on these 3 x 5 products. Built by :class:`ActuatorLayout` itself."""

    __slots__ = ("K", "B", "lo", "hi", "names", "axis", "arrays")

    def __init__(self, layout: ActuatorLayout):
        B = layout.effectiveness(0.0)
        lo, hi = layout.lower(), layout.upper()
        scale = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-12)
        W = np.asarray(layout.weights, dtype=float)
        A = (W[:, None] * B) * scale[None, :]
        eps = 1e-14 * max(float(np.sum(A * A)), 1e-30)
        n = A.shape[1]
        # z = (A^T A + eps I)^-1 A^T W e_row for each commanded row: the same regularised
        # least squares the active-set method solves when no limit is active.
        G = np.linalg.solve(A.T @ A + eps * np.eye(n), A.T)
        K = scale[:, None] * (G[:, list(TAU_ROWS)] * W[list(TAU_ROWS)][None, :])
        self.K = [tuple(float(v) for v in row) for row in K]
        self.B = [tuple(float(v) for v in row) for row in B]
        self.lo, self.hi = [float(v) for v in lo], [float(v) for v in hi]
        self.names = [a.name for a in layout.thrusters]
        #: per actuator, the index (0 surge, 1 pitch, 2 yaw) of the one axis it serves, when the
        #: layout is decoupled (closed-form saturation); None otherwise
        self.axis = _decoupled_groups(self, layout.weights)
        #: ``(K, B, lo, hi, axis)`` as the compiled float paths read them (axis -1: not decoupled)
        self.arrays = (np.array(self.K, dtype=np.float64), np.array(self.B, dtype=np.float64),
                       np.array(self.lo, dtype=np.float64), np.array(self.hi, dtype=np.float64),
                       np.array(self.axis if self.axis is not None else [-1] * len(self.lo), dtype=np.int64))


def _decoupled_groups(lin: _Linear, weights: Sequence[float]) -> list[int] | None:
    """Per actuator the commanded axis its group serves, if the saturated optimum has a closed form.

    It has one when the weighted problem splits into independent groups of actuators (no weighted
    row of the wrench is touched by two groups), each serving exactly one commanded axis, and every
    group's unconstrained command ``K[:, axis] t`` meets its limits at one demand ``t`` per sign,
    with each actuator pushing the way its axis' row of B does. Then, beyond that demand, the
    optimum puts every actuator of the group at that limit (the KKT gradient there is
    ``B[row, a] (capacity - t)``, the multipliers' signs are right) and the axis achieves its
    capacity, ``clip(demand, -capacity, +capacity)``, whatever the other axes do. Plain Python on
    the few numbers (a layout is made per run: numpy's call overhead would dominate)."""
    n = len(lin.lo)
    rows = [{r for r in range(6) if weights[r] > 0 and lin.B[r][a] != 0.0} for a in range(n)]
    group = list(range(n))  # union-find over actuators that share a weighted row

    def root(a: int) -> int:
        while group[a] != a:
            a = group[a]
        return a

    for a in range(n):
        for b in range(a):
            if rows[a] & rows[b]:
                group[root(a)] = root(b)
    axis = [-1] * n
    for g in {root(a) for a in range(n)}:
        members = [a for a in range(n) if root(a) == g]
        served = {i for i, row in enumerate(TAU_ROWS) for a in members if row in rows[a]}
        if len(served) != 1:
            return None
        (i,) = served
        if not _meets_limits_together(lin, members, i):
            return None
        for a in members:
            axis[a] = i
    return axis


def _meets_limits_together(lin: _Linear, members: list[int], i: int) -> bool:
    """The group's commands ``K[a][i] t`` reach their limits at the same ``t`` (to 1e-9), for t > 0
    and t < 0, and each actuator's command has the sign of its contribution to axis ``i``."""
    row = lin.B[TAU_ROWS[i]]
    for a in members:
        k, lo, hi = lin.K[a][i], lin.lo[a], lin.hi[a]
        if lo > 0 or hi < 0 or k == 0.0 or (k > 0) != (row[a] > 0) or row[a] == 0.0:
            return False
    for up in (True, False):  # t at which each actuator is at its limit, pushing up / down
        reach = [(lin.hi[a] if (lin.K[a][i] > 0) == up else lin.lo[a]) / lin.K[a][i] for a in members]
        if max(reach) - min(reach) > 1e-9 * max(abs(r) for r in reach):
            return False
    return True


def _at_limit(lin: _Linear, cmd: list[float]) -> tuple[str, ...]:
    return tuple(nm for nm, c, lo, hi in zip(lin.names, cmd, lin.lo, lin.hi)
                 if hi > lo and c != 0.0 and (lo != 0 or hi != 0)
                 and (c <= lo + 1e-9 * (hi - lo) or c >= hi - 1e-9 * (hi - lo)))


def _linear_allocate(lin: _Linear, t: list[float]) -> AllocationResult | None:
    """The unconstrained optimum if it is inside every limit (the usual case), or a decoupled
    layout's saturated optimum in closed form (compiled: ``law.allocation.linear_allocate``); None
    where the active-set solver must decide."""
    t0, t1, t2 = t
    cmd, wrench = np.empty(len(lin.lo)), np.empty(6)
    how, saturated = law_allocation.linear_allocate(t0, t1, t2, *lin.arrays, cmd, wrench)
    if how == law_allocation.SOLVER:
        return None
    thrust, w = cmd.tolist(), tuple(wrench.tolist())
    achieved = (w[0], w[4], w[5])
    loss = (t0 - achieved[0], t1 - achieved[1], t2 - achieved[2])
    return AllocationResult(thrust=tuple(thrust), fin_angle=(), demanded=(t0, t1, t2), achieved=achieved,
                            achieved_wrench=w, loss=loss, saturated=bool(saturated), at_limit=_at_limit(lin, thrust))


def allocate(layout: ActuatorLayout, tau: Sequence[float], u: float = 0.0) -> AllocationResult:
    """Map ``tau = (tau_u [N], tau_q [N m], tau_r [N m])`` to actuator commands (see module docstring).

    ``u`` is the surge speed [m/s] (fin effectiveness). Non-finite demands raise ValueError."""
    t = [float(v) for v in tau]
    if len(t) != 3 or not all(math.isfinite(v) for v in t):
        raise ValueError(f"tau: expected 3 finite values (tau_u, tau_q, tau_r), got {tau!r}")
    lin = layout._linear
    if lin is not None:
        closed_form = _linear_allocate(lin, t)
        if closed_form is not None:
            return closed_form
    return _active_set_allocate(layout, t, u)


def _active_set_allocate(layout: ActuatorLayout, t: list[float], u: float) -> AllocationResult:
    """The general solution: the box-constrained least squares by the active-set method."""
    B = layout.effectiveness(u)
    lo, hi = layout.lower(), layout.upper()
    scale = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-12)
    W = np.asarray(layout.weights, dtype=float)
    target = np.zeros(6)
    target[list(TAU_ROWS)] = t
    A = (W[:, None] * B) * scale[None, :]
    eps = 1e-14 * max(float(np.sum(A * A)), 1e-30)
    n = A.shape[1]
    A_aug = np.vstack([A, math.sqrt(eps) * np.eye(n)])
    b_aug = np.concatenate([W * target, np.zeros(n)])
    z = _box_lsq(A_aug, b_aug, lo / scale, hi / scale)
    cmd = np.clip(z * scale, lo, hi)
    cmd[np.abs(cmd) < 1e-13 * scale] = 0.0  # numerical dust of the solver is not a command
    wrench = B @ cmd
    achieved = tuple(float(wrench[r]) for r in TAU_ROWS)
    loss = tuple(d - a for d, a in zip(t, achieved))
    tol = [1e-6 * (1.0 + abs(d)) for d in t]
    saturated = any(abs(l_) > tl for l_, tl in zip(loss, tol))
    names = [a.name for a in layout.thrusters] + [f.name for f in layout.fins]
    span = hi - lo
    at_limit = tuple(nm for nm, c, l_, h, s in zip(names, cmd, lo, hi, span)
                     if s > 0 and (c <= l_ + 1e-9 * s or c >= h - 1e-9 * s) and (l_ != 0 or h != 0) and c != 0.0)
    nt = layout.n_thrusters
    return AllocationResult(thrust=tuple(float(v) for v in cmd[:nt]), fin_angle=tuple(float(v) for v in cmd[nt:]),
                            demanded=(t[0], t[1], t[2]), achieved=achieved,  # type: ignore[arg-type]
                            achieved_wrench=tuple(float(v) for v in wrench), loss=loss,  # type: ignore[arg-type]
                            saturated=saturated, at_limit=at_limit)


def achieved_wrench(layout: ActuatorLayout, thrusts: Sequence[float], fin_angles: Sequence[float] = (),
                    u: float = 0.0, clip: bool = True) -> tuple[float, ...]:
    """Commands -> body wrench ``(X, Y, Z, K, M, N)``; the inverse of :func:`allocate`.

    Missing trailing commands count as 0, extra ones (unused bus slots) must be 0. With
    ``clip`` the commands are first limited to the actuators' ranges (as real actuators do)."""
    nt, nf = layout.n_thrusters, layout.n_fins
    th = [float(v) for v in thrusts]
    fa = [float(v) for v in fin_angles]
    for extra, kind in ((th[nt:], "thrust"), (fa[nf:], "fin")):
        if any(v != 0.0 for v in extra):
            raise ValueError(f"non-zero {kind} command for an actuator the layout does not have")
    th = (th + [0.0] * nt)[:nt]
    fa = (fa + [0.0] * nf)[:nf]
    lin = layout._linear
    if lin is not None:
        if not all(math.isfinite(v) for v in th):
            raise ValueError("non-finite actuator command")
        K, B, lo, hi, _ = lin.arrays
        wrench = np.empty(6)
        law_allocation.clipped_wrench(np.array(th, dtype=np.float64), B, lo, hi, clip, wrench)
        return tuple(wrench.tolist())
    cmd = np.array(th + fa, dtype=float)
    if not np.all(np.isfinite(cmd)):
        raise ValueError("non-finite actuator command")
    if clip:
        cmd = np.clip(cmd, layout.lower(), layout.upper())
    return tuple(float(v) for v in layout.effectiveness(u) @ cmd)


def achieved_tau(layout: ActuatorLayout, thrusts: Sequence[float], fin_angles: Sequence[float] = (),
                 u: float = 0.0, clip: bool = True) -> tuple[float, float, float]:
    """Commands -> ``(tau_u, tau_q, tau_r)`` = ``(X, M, N)`` of :func:`achieved_wrench`."""
    w = achieved_wrench(layout, thrusts, fin_angles, u, clip)
    return (w[0], w[4], w[5])
