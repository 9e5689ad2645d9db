"""The QEMU route (placeholder until built)."""

from __future__ import annotations

import shutil

from .routes import GuestRoute


class QemuRoute(GuestRoute):
    name = "qemu"

    def _missing(self) -> str | None:
        if not shutil.which("qemu-system-x86_64"):
            return "qemu-system-x86_64 not found (apt-get install qemu-system-x86)"
        return "not built yet"
