"""Parts a test needs that a developer's machine may lack: skipped there, a failure in CI.

CI (``CI=true``, set by ``.ci/run`` and by CI services) installs every part; if an install failed
there, the tests that need it must fail, not skip, or the run stays green without them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

IN_CI = os.environ.get("CI", "").lower() == "true"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


def need(reason: str) -> None:
    """Skip the test for ``reason``, or fail it in CI."""
    if IN_CI:
        pytest.fail(f"{reason} (CI=true: every part must be installed)")
    pytest.skip(reason)


#: Mark a test that drives MAVProxy: skipped without it, except in CI, where it runs and fails
#: (:func:`require_mavproxy` says why).
needs_mavproxy = pytest.mark.skipif(not MAVPROXY.exists() and not IN_CI, reason="MAVProxy not installed in the venv")


def require_mavproxy() -> Path:
    if not MAVPROXY.exists():
        need(f"MAVProxy not installed: no {MAVPROXY}")
    return MAVPROXY
