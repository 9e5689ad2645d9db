"""The kernel ``vcan0`` the ``vcan`` tests need: skipped where there is none, failed where there must be.

``tools/kernel_can_run.py`` sets ``AUV_REQUIRE_VCAN=1`` for the command it runs on a kernel with
CAN (the host or a guest); there a missing ``vcan0`` is a broken route, so the test fails instead
of reporting a skip that CI would count as green.
"""

from __future__ import annotations

import os

import pytest

from autopilot.links.can.bus import socketcan_available


def require_vcan(channel: str = "vcan0") -> None:
    """Skip the calling test if ``channel`` is not a usable SocketCAN bus, or fail if it must be."""
    if socketcan_available(channel):
        return
    if os.environ.get("AUV_REQUIRE_VCAN") == "1":
        pytest.fail(f"no SocketCAN {channel}, although the kernel CAN runner promised one (AUV_REQUIRE_VCAN=1)")
    pytest.skip(f"no SocketCAN {channel} here (run with: python tools/kernel_can_run.py -- CMD)")
