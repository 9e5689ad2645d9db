"""The ways to get a kernel SocketCAN ``vcan0`` for a command, each with a real probe.

Routes, in the order they are tried (the first whose probe passes runs the command):

1. ``native``: the host kernel itself, if it has ``AF_CAN`` and a ``vcan0`` exists or can be made.
2. ``uml``: Debian's User-Mode Linux kernel, with the XSAVE shim (``uml_xsave_fix.c``, built by the
   host's C compiler into a cache) preloaded for UML's process when the host's XSAVE area is larger
   than UML's (Intel CPUs with AMX).
3. ``qemu``: QEMU with Debian's kernel, hardware KVM when ``/dev/kvm`` really is one (``vmx`` /
   ``svm`` in the CPU flags, not the paravirtual ``kvm_pvm``), software emulation (TCG) otherwise.

A guest route's probe boots the guest, brings ``vcan0`` up and runs ``fp_check.py`` inside, whose
digests must equal the host's: a guest that restores floating-point registers wrongly fails the
probe loudly instead of corrupting a simulation. ``AUV_KERNEL_CAN_ROUTE=native|uml|qemu`` forces a
route; a forced route that fails is an error, never a fall-back.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Sequence

from . import guest

ROUTE_ENV = "AUV_KERNEL_CAN_ROUTE"
FP_CHECK = Path(__file__).with_name("fp_check.py")


class Route(Protocol):
    """One way to run a command where a kernel ``vcan0`` exists."""

    name: str

    def probe(self) -> str | None:
        """None when the route works here (it is then ready to run), else why it does not."""

    def run(self, cmd: list[str], timeout: float) -> int:
        """Run ``cmd`` with ``vcan0`` up, stream its output; its exit status."""


@dataclass
class Choice:
    """The route chosen (None if none works) and one line per route saying what happened to it."""

    route: Route | None
    lines: list[str] = field(default_factory=list)

    def report(self) -> str:
        return "\n".join(self.lines)


def choose_route(routes: Sequence[Route], forced: str | None = None) -> Choice:
    """Probe ``routes`` in order and take the first that works; ``forced`` names the only one tried.

    Pure decision logic: the probes are the routes' own, so a test can hand in routes whose probes
    fail in any pattern.
    """
    names = [r.name for r in routes]
    if forced is not None and forced not in names:
        return Choice(None, [f"{ROUTE_ENV}={forced}: unknown route (one of {', '.join(names)})"])
    choice = Choice(None)
    for route in routes:
        if choice.route is not None:
            choice.lines.append(f"route {route.name}: not tried ({choice.route.name} works)")
            continue
        if forced is not None and route.name != forced:
            choice.lines.append(f"route {route.name}: skipped ({ROUTE_ENV}={forced})")
            continue
        reason = route.probe()
        if reason is None:
            choice.route = route
            choice.lines.append(f"route {route.name}: chosen" + (f" (forced by {ROUTE_ENV})" if forced else ""))
        else:
            choice.lines.append(f"route {route.name}: unusable: {reason}")
    return choice


def host_fp_digests(python: str = sys.executable) -> dict[str, str]:
    """The floating-point check's digests computed on the host."""
    out = subprocess.run([python, str(FP_CHECK)], capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout)


def fp_mismatch(host: dict[str, str], guest_stdout: bytes) -> str | None:
    """None if the guest's fp_check output equals the host's digests, else what differs."""
    try:
        inside = json.loads(guest_stdout.decode(errors="replace").strip().splitlines()[-1])
    except (ValueError, IndexError):
        return f"the floating-point check printed no digests ({guest_stdout[-200:]!r})"
    bad = sorted(k for k in host if inside.get(k) != host[k])
    if bad:
        return f"floating point differs inside the guest ({', '.join(bad)}): broken register restore"
    return None


class NativeRoute:
    """The host kernel: ``AF_CAN`` present and ``vcan0`` there or creatable (root)."""

    name = "native"

    def probe(self) -> str | None:
        if not hasattr(socket, "AF_CAN"):
            return "this Python has no AF_CAN"
        try:
            socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        except OSError as exc:
            return f"the host kernel has no CAN (socket(AF_CAN): {exc.strerror})"
        if not Path("/sys/class/net/vcan0").exists():
            made = subprocess.run(["ip", "link", "add", "dev", "vcan0", "type", "vcan"], capture_output=True, text=True)
            if made.returncode != 0:
                return f"no vcan0 and cannot create one ({made.stderr.strip() or made.returncode})"
        up = subprocess.run(["ip", "link", "set", "vcan0", "up"], capture_output=True, text=True)
        if up.returncode != 0:
            return f"cannot bring vcan0 up ({up.stderr.strip()})"
        return None

    def run(self, cmd: list[str], timeout: float) -> int:
        env = dict(os.environ, AUV_REQUIRE_VCAN="1")
        try:
            return subprocess.run(cmd, cwd=guest.REPO, env=env, timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            return guest.RC_TIMEOUT


class GuestRoute:
    """A route that boots a guest kernel; subclasses say how (``_argv``) and what it needs."""

    name = "guest"
    probe_timeout_s = 90.0

    def __init__(self, python: str = sys.executable) -> None:
        self.python = python
        self.last_probe: guest.GuestResult | None = None

    def _missing(self) -> str | None:
        """Why the route's parts are not on this machine, or None."""
        raise NotImplementedError

    def _modroot(self) -> Path | None:
        """A folder whose lib/modules/<version> holds the guest kernel's modules (None: the workdir)."""
        return None

    def _prepare(self, work: guest.GuestWorkdir) -> None:
        """Anything the guest needs in its scratch folder before it boots."""

    def _cleanup(self, work: guest.GuestWorkdir) -> None:
        """Anything the guest leaves behind on the host after it stops."""

    def _argv(self, work: guest.GuestWorkdir, init: Path) -> tuple[list[str], dict[str, str]]:
        """The host command that boots the guest with ``init`` as PID 1, and its environment."""
        raise NotImplementedError

    def _boot(self, cmd: list[str], timeout: float, stream: bool) -> guest.GuestResult:
        work = guest.GuestWorkdir(self._modroot())
        try:
            self._prepare(work)
            init = work.write_init(cmd, guest.guest_env(), self._pre_mount())
            argv, env = self._argv(work, init)
            return work.run(argv, env, timeout, stream)
        finally:
            self._cleanup(work)
            work.close()

    def _pre_mount(self) -> str:
        return ""

    def probe(self) -> str | None:
        missing = self._missing()
        if missing:
            return missing
        try:
            host = host_fp_digests(self.python)
        except (subprocess.SubprocessError, ValueError) as exc:
            return f"the floating-point check fails on the host itself ({exc})"
        res = self._boot([self.python, str(FP_CHECK)], self.probe_timeout_s, stream=False)
        self.last_probe = res
        if res.boot_to_vcan_s is None:
            last = [ln for ln in res.console_tail.splitlines() if ln.strip()][-3:]
            return f"the guest did not bring vcan0 up (rc {res.rc}; console: {' | '.join(last)[-300:]})"
        if res.rc != 0:
            err = res.stderr.decode(errors="replace").strip().splitlines()[-1:]
            return f"the floating-point check failed inside the guest (rc {res.rc}: {' '.join(err)[-300:]})"
        return fp_mismatch(host, res.stdout)

    def run(self, cmd: list[str], timeout: float) -> int:
        res = self._boot(cmd, timeout, stream=True)
        boot = f"{res.boot_to_vcan_s:.1f} s" if res.boot_to_vcan_s is not None else "never"
        print(f"kernel_can: {self.name} guest: vcan0 up after {boot}, exit {res.rc} after {res.seconds:.1f} s",
              file=sys.stderr)
        if res.rc == guest.RC_GUEST_FAILED:
            sys.stderr.write(res.console_tail)
            print("kernel_can: the guest stopped before the command finished", file=sys.stderr)
        elif res.rc == guest.RC_TIMEOUT:
            print(f"kernel_can: timeout after {timeout} s", file=sys.stderr)
        return res.rc
