"""Navigation errors: what the controller is given instead of the plant's true state.

Per signal of the state ``(x, y, z, theta, psi, u, v, w, q, r)`` (SI units of the signal): a
latency (``delay_s``, whole control ticks), a constant ``bias``, a correlated error (first-order
Gauss-Markov, ``markov_std`` and ``markov_time_s``), white Gaussian ``noise``, then rounding to the
output resolution ``quantum``, in that order::

    nav_i[k] = quantise(true_i[k - d_i] + bias_i + m_i[k] + noise_i * n_i[k])
    m_i[k+1] = a_i m_i[k] + sqrt(1 - a_i^2) markov_std_i g_i[k],   a_i = exp(-dt / markov_time_s_i)

(``m_i[0]`` is drawn from its stationary distribution). Every random number comes from one
``numpy`` PCG64 generator seeded with ``seed``, 20 normal draws per tick in a fixed order,
whatever the model, so the errors depend only on the seed and the tick: the in-process harness
and the software-in-the-loop bridge, fed the same true states, give the controller the same
navigation solution. ``auv-sim run --nav-noise off|default|FILE.yaml [--nav-seed N]``; the
default model and the reasons for its figures are in ``nav_noise_default.yaml`` next to this file.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields
from math import exp, sqrt
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from autopilot.core.params import STATE_NAMES, ConfigError

DEFAULT_MODEL_PATH = Path(__file__).with_name("nav_noise_default.yaml")
NAV_NOISE_CHOICES = ("off", "default")


@dataclass(frozen=True)
class SignalErrors:
    """The errors of one navigation signal (see the module docstring)."""

    noise: float = 0.0
    bias: float = 0.0
    markov_std: float = 0.0
    markov_time_s: float = 0.0
    quantum: float = 0.0
    delay_s: float = 0.0

    @classmethod
    def from_dict(cls, data: Any, where: str) -> "SignalErrors":
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping")
        names = [f.name for f in fields(cls)]
        values = {}
        for k, v in data.items():
            if k not in names:
                raise ConfigError(f"{where}.{k}: unknown key (expected one of {', '.join(names)})")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not abs(v) < float("inf"):
                raise ConfigError(f"{where}.{k}: must be a finite number, got {v!r}")
            if k != "bias" and v < 0:
                raise ConfigError(f"{where}.{k}: must be >= 0, got {v!r}")
            values[k] = float(v)
        se = cls(**values)
        if se.markov_std > 0 and not se.markov_time_s > 0:
            raise ConfigError(f"{where}.markov_time_s: must be > 0 when markov_std is set")
        return se


@dataclass(frozen=True)
class NavErrorModel:
    """Errors of the ten state signals, in STATE_NAMES order."""

    signals: tuple[SignalErrors, ...]
    name: str = "custom"

    @classmethod
    def from_dict(cls, data: Any, name: str = "custom", where: str = "nav_noise") -> "NavErrorModel":
        if not isinstance(data, Mapping) or set(data) - {"signals"}:
            raise ConfigError(f"{where}: expected a mapping with one key, signals")
        sig = data.get("signals") or {}
        if not isinstance(sig, Mapping):
            raise ConfigError(f"{where}.signals: expected a mapping of signal name -> errors")
        for k in sig:
            if k not in STATE_NAMES:
                raise ConfigError(f"{where}.signals.{k}: unknown signal (expected one of {', '.join(STATE_NAMES)})")
        return cls(tuple(SignalErrors.from_dict(sig.get(n, {}) or {}, f"{where}.signals.{n}") for n in STATE_NAMES),
                   name)

    @classmethod
    def load(cls, path: str | Path) -> "NavErrorModel":
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
        return cls.from_dict(data, name=str(path), where=str(path))

    def with_name(self, name: str) -> "NavErrorModel":
        return NavErrorModel(self.signals, name)

    def to_dict(self) -> dict:
        return {"signals": {n: {f.name: getattr(s, f.name) for f in fields(s) if getattr(s, f.name)}
                            for n, s in zip(STATE_NAMES, self.signals)}}


def load_model(choice: str) -> NavErrorModel | None:
    """``off`` -> None, ``default`` -> the shipped model, else a YAML file."""
    if choice == "off":
        return None
    if choice == "default":
        return NavErrorModel.load(DEFAULT_MODEL_PATH).with_name("default")
    path = Path(choice)
    if not path.is_file():
        raise ConfigError(f"--nav-noise {choice!r}: expected off, default or a YAML file")
    return NavErrorModel.load(path)

#: Normal draws per tick: one white-noise and one Gauss-Markov draw per signal.
DRAWS_PER_TICK = 2 * len(STATE_NAMES)


class NavigationErrors:
    """Turns the true state into the navigation solution, tick by tick (deterministic per seed)."""

    def __init__(self, model: NavErrorModel, seed: int = 1):
        self.model = model
        self.seed = int(seed)
        self.reset(0.01)

    def reset(self, dt: float) -> None:
        """Start over (tick 0) for a control period ``dt`` [s]."""
        self.dt = float(dt)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        sig = self.model.signals
        self._delay = [int(round(s.delay_s / dt)) for s in sig]
        self._history: deque = deque(maxlen=max(self._delay) + 1)
        self._a = [exp(-dt / s.markov_time_s) if s.markov_std > 0 else 0.0 for s in sig]
        self._b = [sqrt(1.0 - a * a) * s.markov_std for a, s in zip(self._a, sig)]
        self._markov: list[float] | None = None

    def measure(self, true_state: Sequence[float]) -> tuple[float, ...]:
        """The navigation solution for this tick's true state (call once per tick, in order)."""
        self._history.append(tuple(true_state))
        draws = self._rng.standard_normal(DRAWS_PER_TICK).tolist()
        n = len(STATE_NAMES)
        white, kicks = draws[:n], draws[n:]
        if self._markov is None:  # stationary start
            self._markov = [s.markov_std * g for s, g in zip(self.model.signals, kicks)]
        h = self._history
        out = []
        for i, s in enumerate(self.model.signals):
            value = h[max(0, len(h) - 1 - self._delay[i])][i] + s.bias + self._markov[i] + s.noise * white[i]
            if s.quantum > 0:
                value = s.quantum * round(value / s.quantum)
            out.append(value)
        self._markov = [a * m + b * g for a, b, m, g in zip(self._a, self._b, self._markov, kicks)]
        return tuple(out)

    def describe(self) -> dict[str, Any]:
        return {"model": self.model.name, "seed": self.seed}


def from_choice(choice: str, seed: int = 1) -> NavigationErrors | None:
    model = load_model(choice)
    return None if model is None else NavigationErrors(model, seed)
