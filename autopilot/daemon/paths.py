"""The daemon's default directories (no imports beyond the standard library: the CLI reads them
before numba is imported)."""

from __future__ import annotations

import os
from pathlib import Path


def default_state_dir() -> Path:
    """``state_dir: null``: ``$XDG_STATE_HOME/auv-autopilot`` (``~/.local/state/auv-autopilot``)."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "auv-autopilot"
