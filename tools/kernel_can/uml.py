"""The User-Mode Linux route: Debian's ``linux.uml`` with the host's ``/`` over hostfs.

Debian's ``user-mode-linux`` package (kernel 6.1) ships vcan, can-raw and can-bcm as modules under
``/usr/lib/uml/modules/<version>``; the guest cannot find them by itself (there is no
``/lib/modules/<version>`` on the host), so the route builds a tree ``<work>/lib/modules/<version>``
pointing there and loads with ``modprobe -d <work>``.

On hosts whose ptrace XSAVE area is larger than the one UML hands the kernel (AMX: 11008 bytes
against UML's 2696), UML panics at boot ("ptrace set fp regs failed, errno = 14"); the route then
preloads the shim ``uml_xsave_fix.c`` for UML's process only (see that file for the why).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from . import cbuild, guest
from .routes import GuestRoute

UML_MODULES = Path("/usr/lib/uml/modules")
UML_XSTATE_BYTES = 2696     # the XSAVE buffer Debian's UML 6.1 passes to PTRACE_SETREGSET (strace)


def host_xstate_bytes() -> int:
    """The host kernel's ptrace XSAVE area size in bytes (the probe program, built from the shim's source)."""
    probe = cbuild.build("uml_xsave_fix.c", "xsave_probe", ["-O2", "-DXSAVE_PROBE"])
    out = subprocess.run([str(probe)], capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        raise RuntimeError(f"xsave probe failed: {out.stderr.strip()}")
    return int(out.stdout.strip())


def xsave_shim_needed(host_bytes: int, uml_bytes: int = UML_XSTATE_BYTES) -> bool:
    """UML's short SETREGSET fails exactly when the host's XSAVE area is larger than UML's buffer."""
    return host_bytes > uml_bytes


class UmlRoute(GuestRoute):
    name = "uml"
    probe_timeout_s = 60.0

    def __init__(self, python: str) -> None:
        super().__init__(python)
        self.kernel = shutil.which("linux.uml") or shutil.which("linux")
        self.preload: Path | None = None
        self.note = ""

    def _version(self) -> str | None:
        if not UML_MODULES.is_dir():
            return None
        versions = sorted(p.name for p in UML_MODULES.iterdir() if (p / "modules.dep").exists())
        return versions[-1] if versions else None

    def _missing(self) -> str | None:
        if not self.kernel:
            return "linux.uml not found (apt-get install user-mode-linux kmod)"
        if not shutil.which("modprobe") and not Path("/sbin/modprobe").exists():
            return "modprobe not found (apt-get install kmod)"
        if not self._version():
            return f"no UML module tree under {UML_MODULES}"
        try:
            host_bytes = host_xstate_bytes()
            if xsave_shim_needed(host_bytes):
                self.preload = cbuild.build("uml_xsave_fix.c", "uml_xsave_fix.so", ["-O2", "-shared", "-fPIC", "-ldl"])
                self.note = f"XSAVE shim preloaded (host XSAVE {host_bytes} B > UML's {UML_XSTATE_BYTES} B)"
            else:
                self.note = f"no XSAVE shim needed (host XSAVE {host_bytes} B)"
        except (RuntimeError, OSError, ValueError, subprocess.SubprocessError) as exc:
            return f"cannot prepare the XSAVE shim: {exc}"
        return None

    def _prepare(self, work: guest.GuestWorkdir) -> None:
        version = self._version()
        (work.path / "lib" / "modules").mkdir(parents=True)
        (work.path / "lib" / "modules" / version).symlink_to(UML_MODULES / version)

    def _umid(self, work: guest.GuestWorkdir) -> str:
        return f"kernel_can-{os.getpid()}-{work.path.name[-8:]}"

    def _cleanup(self, work: guest.GuestWorkdir) -> None:
        # UML leaves its mconsole socket folder behind; it holds nothing worth keeping
        shutil.rmtree(Path(os.environ.get("HOME", "/root")) / ".uml" / self._umid(work), ignore_errors=True)

    def _argv(self, work: guest.GuestWorkdir, init: Path) -> tuple[list[str], dict[str, str]]:
        umid = self._umid(work)
        argv = [self.kernel, "mem=1024M", "root=/dev/root", "rootfstype=hostfs", "rootflags=/", "rw",
                f"init={init}", "quiet", "con=null", "con0=null,fd:1", "con1=null", "ssl=null", f"umid={umid}"]
        env = dict(os.environ, TMPDIR="/dev/shm")
        env.pop("LD_PRELOAD", None)
        if self.preload:
            env["LD_PRELOAD"] = str(self.preload)   # UML's process only; the tests themselves run without it
        return argv, env

    def probe(self) -> str | None:
        reason = super().probe()
        if reason is None and self.note:
            print(f"kernel_can: uml: {self.note}", flush=True)
        return reason
