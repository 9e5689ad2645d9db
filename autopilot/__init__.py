"""AUV autopilot: saturated adaptive backstepping control (Rezazadegan et al. 2015)."""
__version__ = "0.1.0"

from .numba_cache import invalidate_if_stale as _invalidate_if_stale

_invalidate_if_stale()
