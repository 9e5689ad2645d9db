"""What every guest route shares: the init script, the command's output, its exit status.

A guest (User-Mode Linux or QEMU) boots with the host's ``/`` as its root file system (hostfs or
9p), so it sees this checkout, the venv and Python unchanged; as root, its writes land in the real
files. Its init script (PID 1) mounts proc/sysfs/tmpfs, loads ``vcan can-raw can-bcm`` with
``modprobe -d MODROOT`` (also set as the kernel's modprobe helper, so BCM autoloads), brings
``vcan0`` up, runs the command in the checkout with a small set of the caller's environment,
writes its exit status to a file the host reads, and powers off.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
ENV_ALLOW = ("PATH", "HOME", "LANG", "LC_ALL", "LC_CTYPE", "TERM", "VIRTUAL_ENV", "PYTHONPATH", "PYTHONHASHSEED",
             "PYTHONDONTWRITEBYTECODE", "PYTHONUNBUFFERED", "CI", "PYTEST_ADDOPTS")
ENV_PREFIX_ALLOW = ("HYPOTHESIS_", "AUV_")

# Exit statuses of a guest run that did not give the command's own.
RC_TIMEOUT = 124
RC_GUEST_FAILED = 125


def guest_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The caller's environment as the guest command sees it (an allow-list, plus ``extra``)."""
    env = {k: v for k, v in os.environ.items() if k in ENV_ALLOW or k.startswith(ENV_PREFIX_ALLOW)}
    env.update(extra or {})
    env.setdefault("HOME", "/root")
    env.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    env["AUV_REQUIRE_VCAN"] = "1"   # inside a guest a missing vcan0 fails the vcan tests, never skips them
    return env


def init_script(work: Path, modroot: Path, cmd: list[str], env: dict[str, str], pre_mount: str = "") -> str:
    """The guest's PID 1: set up, bring vcan0 up, run ``cmd`` in the checkout, power off."""
    q = shlex.quote
    exports = "\n".join(f"  export {k}={q(v)}" for k, v in sorted(env.items()))
    return f"""#!/bin/sh
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
{pre_mount}
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t tmpfs tmpfs /run
[ -d /dev/shm ] && mount -t tmpfs tmpfs /dev/shm
echo {q(str(work / 'modprobe.sh'))} > /proc/sys/kernel/modprobe
ok=1
for m in vcan can-raw can-bcm; do
  modprobe -d {q(str(modroot))} $m || {{ echo "guest: modprobe $m failed"; ok=0; }}
done
ip link add dev vcan0 type vcan && ip link set vcan0 up || ok=0
ip link set lo up
if [ $ok = 1 ]; then
  : > {q(str(work / 'vcan_up'))}
{exports}
  cd {q(str(REPO))}
  {" ".join(q(c) for c in cmd)} > {q(str(work / 'stdout'))} 2> {q(str(work / 'stderr'))} < /dev/null
  echo $? > {q(str(work / 'rc.tmp'))}
  mv {q(str(work / 'rc.tmp'))} {q(str(work / 'rc'))}
else
  echo "guest: setup failed"
fi
sync
echo o > /proc/sysrq-trigger
sleep 30
"""


class _Tail(threading.Thread):
    """Streams a growing file to a host stream until stopped, then flushes the rest."""

    def __init__(self, path: Path, out) -> None:
        super().__init__(daemon=True)
        self.path, self.out, self.pos = path, out, 0
        self.done = threading.Event()

    def _pump(self) -> None:
        try:
            with open(self.path, "rb") as fh:
                fh.seek(self.pos)
                data = fh.read()
        except FileNotFoundError:
            return
        if data and self.out is not None:
            self.pos += len(data)
            self.out.buffer.write(data)
            self.out.flush()

    def run(self) -> None:
        while not self.done.wait(0.2):
            self._pump()
        self._pump()


@dataclass
class GuestResult:
    """How a guest run ended. ``rc`` is the command's exit status, or RC_TIMEOUT / RC_GUEST_FAILED."""

    rc: int
    seconds: float
    boot_to_vcan_s: float | None   # host start to vcan0 up inside, None if it never came up
    console_tail: str              # the guest console's last lines (what a failed boot printed)
    stdout: bytes
    stderr: bytes


class GuestWorkdir:
    """A scratch folder the guest and the host share: init script, modprobe helper, output files."""

    def __init__(self, modroot: Path | None = None) -> None:
        self.path = Path(tempfile.mkdtemp(prefix="kernel_can-", dir="/tmp"))
        self.modroot = modroot or self.path
        helper = self.path / "modprobe.sh"
        helper.write_text(f"#!/bin/sh\nexec /sbin/modprobe -d {shlex.quote(str(self.modroot))} \"$@\"\n")
        helper.chmod(0o755)
        for name in ("stdout", "stderr"):
            (self.path / name).touch()

    def write_init(self, cmd: list[str], env: dict[str, str], pre_mount: str = "") -> Path:
        init = self.path / "init.sh"
        init.write_text(init_script(self.path, self.modroot, cmd, env, pre_mount))
        init.chmod(0o755)
        return init

    def run(self, argv: list[str], env: dict[str, str], timeout: float, stream: bool) -> GuestResult:
        """Boot the guest (``argv``), stream the command's output if ``stream``, wait for power-off."""
        t0 = time.time()
        console_path = self.path / "console"
        tails = [_Tail(self.path / "stdout", sys.stdout if stream else None),
                 _Tail(self.path / "stderr", sys.stderr if stream else None)]
        for t in tails:
            t.start()
        with open(console_path, "wb") as console:
            proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=console, stderr=subprocess.STDOUT,
                                    env=env, start_new_session=True)
            boot_s = None
            while proc.poll() is None and time.time() - t0 < timeout:
                if boot_s is None and (self.path / "vcan_up").exists():
                    boot_s = time.time() - t0   # the host's clock: a TCG guest's own clock drifts
                time.sleep(0.05)
            timed_out = proc.poll() is None
            try:
                os.killpg(proc.pid, 9)    # power-off can leave helper processes of the guest behind
            except ProcessLookupError:
                pass
            proc.wait()
        for t in tails:
            t.done.set()
            t.join()
        return self._result(t0, boot_s, timed_out, console_path)

    def _result(self, t0: float, boot: float | None, timed_out: bool, console_path: Path) -> GuestResult:
        seconds = time.time() - t0
        tail = console_path.read_text(errors="replace")[-4000:]
        out = (self.path / "stdout").read_bytes()
        err = (self.path / "stderr").read_bytes()
        rc_file = self.path / "rc"
        if rc_file.exists() and rc_file.read_text().strip():
            return GuestResult(int(rc_file.read_text()), seconds, boot, tail, out, err)
        return GuestResult(RC_TIMEOUT if timed_out else RC_GUEST_FAILED, seconds, boot, tail, out, err)

    def close(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
