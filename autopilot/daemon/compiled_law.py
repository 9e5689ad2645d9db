"""The compiled control law at the daemon's start: where numba keeps its cache, and the warm-up.

numba compiles the law (``autopilot/core/law``) on its first call and caches the machine code
next to the sources (``__pycache__``). Two things a vehicle's daemon must not do:

* fail to start because the package is installed read-only: numba then looks for another
  writable place and, finding none, raises at import. :func:`use_state_dir_cache` points it at
  ``<state_dir>/numba-cache`` (the daemon owns that directory) when the package's own folder is
  not writable; it must run before anything imports numba, so the CLI calls it first.
* compile in flight: the first tick would stall for seconds. :func:`warm_up` runs one step of the
  controller as the daemon ships it (and the allocation) before the loop starts, so the loop only
  ever calls code that is already compiled. ``auv-autopilot --precompile`` does the same and
  exits, to fill the cache at install time.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import time
from pathlib import Path

log = logging.getLogger("autopilot")

CACHE_ENV = "NUMBA_CACHE_DIR"


def law_dir() -> Path:
    """The folder of the compiled law's sources (found without importing it, or numba)."""
    spec = importlib.util.find_spec("autopilot.core.law")
    assert spec is not None and spec.submodule_search_locations
    return Path(list(spec.submodule_search_locations)[0])


def use_state_dir_cache(state_dir: str | os.PathLike | None) -> Path | None:
    """Point numba's cache at ``<state_dir>/numba-cache`` if the law's own folder is not writable
    and no ``NUMBA_CACHE_DIR`` is set; returns the directory chosen, or None (numba's default)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    here = law_dir()
    cache = here / "__pycache__"
    if os.access(cache if cache.exists() else here, os.W_OK):
        return None
    if state_dir is None:
        return None
    target = Path(state_dir) / "numba-cache"
    target.mkdir(parents=True, exist_ok=True)
    os.environ[CACHE_ENV] = str(target)
    return target


def warm_up(kinds=("saturated",)) -> float:
    """Compile (or load from the cache) every compiled function a tick of a controller of ``kinds``
    calls (the adaptive law always, as before; with ``"pid"`` the baseline
    too); returns the seconds it took (about 0.2 s from a warm cache, several seconds cold)."""
    t0 = time.perf_counter()
    from autopilot.core.allocation import default_layout
    from autopilot.core.controller import AdaptiveController, ControllerGains, ReferenceSample
    from autopilot.core.params import VehicleParams

    state = (1.0, -2.0, 3.0, 0.05, 0.3, 1.0, 0.05, -0.02, 0.01, 0.02)
    ref = ReferenceSample((0.0, 0.0, 2.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0), (1.5, 0.0, 0.0, 0.0, 0.0) + (0.0,) * 5)
    for kw in ({}, {"current_compensation": True, "actuators": default_layout(),
                    "gains": ControllerGains(nav_filter_bw=4.0)}):
        ctrl = AdaptiveController(VehicleParams(), **kw)
        ctrl.step(state, ref, 0.01)
        ctrl.step(state, ref, 0.01)
    if "pid" in kinds:  # controller.kind: pid (docs/pid.md)
        from autopilot.core.pid import PidController

        PidController(VehicleParams(), actuators=default_layout()).step(state, ref, 0.01)
    _warm_reference(ref.sd)
    return time.perf_counter() - t0


def _warm_reference(sd0) -> None:
    """The reference generator the guidance advances every tick (with and without a depth schedule),
    and the angle wrap the guidance calls (without it the first tick after arming compiled it)."""
    from autopilot.core.params import VehicleParams
    from autopilot.core.reference import CommandedReferenceTorques, PaperReferenceTorques, VirtualVehicle
    from autopilot.core.virtual_controls import wrap_angle

    wrap_angle(1.0)
    for torques in (CommandedReferenceTorques(), CommandedReferenceTorques(depth_schedule=((0.0, 5.0),)),
                    PaperReferenceTorques()):
        reference = VirtualVehicle(VehicleParams(), sd0, torques, 0.01)
        reference.sample()
        reference.step(0.01)
        reference.rate(0.0, sd0)


def precompile_report() -> str:
    """``auv-autopilot --precompile``: warm the cache and say where it is and what it cost."""
    seconds = warm_up(("saturated", "pid"))
    where = os.environ.get(CACHE_ENV) or str(law_dir() / "__pycache__")
    return f"compiled control law ready in {seconds:.2f} s (cache: {where})"
