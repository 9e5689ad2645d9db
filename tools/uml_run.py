#!/usr/bin/env python3
"""Run a command inside User-Mode Linux with a real SocketCAN ``vcan0``.

    python tools/uml_run.py [--timeout S] [--mem 1024M] [--env K=V ...] -- CMD ARGS...

The host kernel has no CAN; Debian's ``user-mode-linux`` kernel (``linux.uml``, 6.1) has it as
modules. The guest boots with the host's ``/`` as its root over hostfs, so it sees this
checkout, the venv and Python unchanged (as root: writes land in the real files). Its init
script (PID 1) mounts proc/sysfs/tmpfs, loads ``vcan can-raw can-bcm`` from a module tree
pointing at ``/usr/lib/uml/modules/<version>`` (also set as the kernel's modprobe helper, so
BCM autoloads), brings ``vcan0`` up, runs CMD in the checkout directory with a small set of the
caller's environment variables, stores its exit status and powers off.

CMD's stdout and stderr are forwarded (streamed while it runs) and its exit status is returned;
124 on timeout, 125 when the guest failed before CMD ran (the guest console is then shown).
Needs ``apt-get install -y user-mode-linux kmod``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
UML_MODULES = Path("/usr/lib/uml/modules")
ENV_ALLOW = ("PATH", "HOME", "LANG", "LC_ALL", "LC_CTYPE", "TERM", "VIRTUAL_ENV", "PYTHONPATH", "PYTHONHASHSEED",
             "PYTHONDONTWRITEBYTECODE", "PYTHONUNBUFFERED", "CI", "PYTEST_ADDOPTS")
ENV_PREFIX_ALLOW = ("HYPOTHESIS_", "AUV_")


def _find_kernel() -> str:
    for cand in ("linux.uml", "/usr/bin/linux.uml", "linux"):
        p = shutil.which(cand)
        if p:
            return p
    raise SystemExit("uml_run: linux.uml not found (apt-get install -y user-mode-linux kmod)")


def _module_version() -> str:
    if not UML_MODULES.is_dir():
        raise SystemExit(f"uml_run: {UML_MODULES} missing (apt-get install -y user-mode-linux)")
    versions = sorted(p.name for p in UML_MODULES.iterdir() if (p / "modules.dep").exists())
    if not versions:
        raise SystemExit(f"uml_run: no module tree under {UML_MODULES}")
    return versions[-1]


def _init_script(tmp: Path, cmd: list[str], cwd: Path, env: dict[str, str]) -> str:
    q = shlex.quote
    exports = "\n".join(f"export {k}={q(v)}" for k, v in sorted(env.items()))
    return f"""#!/bin/sh
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t tmpfs tmpfs /run
[ -d /dev/shm ] && mount -t tmpfs tmpfs /dev/shm
echo {q(str(tmp / 'modprobe.sh'))} > /proc/sys/kernel/modprobe
ok=1
for m in vcan can-raw can-bcm; do
  modprobe -d {q(str(tmp))} $m || {{ echo "uml_run: modprobe $m failed"; ok=0; }}
done
ip link add dev vcan0 type vcan && ip link set vcan0 up || ok=0
ip link set lo up
if [ $ok = 1 ]; then
  {exports}
  cd {q(str(cwd))}
  {" ".join(q(c) for c in cmd)} > {q(str(tmp / 'stdout'))} 2> {q(str(tmp / 'stderr'))} < /dev/null
  echo $? > {q(str(tmp / 'rc.tmp'))}
  mv {q(str(tmp / 'rc.tmp'))} {q(str(tmp / 'rc'))}
else
  echo "uml_run: guest setup failed"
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
        if data:
            self.pos += len(data)
            self.out.buffer.write(data)
            self.out.flush()

    def run(self) -> None:
        while not self.done.wait(0.2):
            self._pump()
        self._pump()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="uml_run.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds before the guest is killed (default 300)")
    ap.add_argument("--mem", default="1024M", help="guest memory (default 1024M)")
    ap.add_argument("--env", action="append", default=[], metavar="K=V", help="extra environment variable for CMD")
    ap.add_argument("cmd", nargs=argparse.REMAINDER, help="-- CMD ARGS...")
    args = ap.parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        ap.error("no command given (use: -- CMD ARGS...)")

    kernel = _find_kernel()
    version = _module_version()
    env = {k: v for k, v in os.environ.items() if k in ENV_ALLOW or k.startswith(ENV_PREFIX_ALLOW)}
    for kv in args.env:
        k, sep, v = kv.partition("=")
        if not sep or not k:
            ap.error(f"--env expects K=V, got {kv!r}")
        env[k] = v
    env.setdefault("HOME", "/root")
    env["PYTHONDONTWRITEBYTECODE"] = env.get("PYTHONDONTWRITEBYTECODE", "1")
    env["AUV_UML_GUEST"] = "1"

    tmp = Path(tempfile.mkdtemp(prefix="uml_run-", dir="/tmp"))
    try:
        (tmp / "lib" / "modules").mkdir(parents=True)
        (tmp / "lib" / "modules" / version).symlink_to(UML_MODULES / version)
        modprobe = tmp / "modprobe.sh"
        modprobe.write_text(f"#!/bin/sh\nexec /sbin/modprobe -d {shlex.quote(str(tmp))} \"$@\"\n")
        modprobe.chmod(0o755)
        init = tmp / "init.sh"
        init.write_text(_init_script(tmp, cmd, REPO, env))
        init.chmod(0o755)
        (tmp / "stdout").touch()
        (tmp / "stderr").touch()
        console = open(tmp / "console", "wb")
        uml_env = dict(os.environ, TMPDIR="/dev/shm")
        argv_uml = [kernel, f"mem={args.mem}", "root=/dev/root", "rootfstype=hostfs", "rootflags=/", "rw",
                    f"init={init}", "quiet", "con=null", "con0=null,fd:1", "con1=null", "ssl=null",
                    f"umid=uml_run-{os.getpid()}"]
        tails = [_Tail(tmp / "stdout", sys.stdout), _Tail(tmp / "stderr", sys.stderr)]
        for t in tails:
            t.start()
        t0 = time.monotonic()
        proc = subprocess.Popen(argv_uml, stdin=subprocess.DEVNULL, stdout=console, stderr=subprocess.STDOUT,
                                env=uml_env, start_new_session=True)
        timed_out = False
        try:
            proc.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(proc.pid, 9)
            proc.wait()
        # power-off can leave helper threads of the UML process group behind
        try:
            os.killpg(proc.pid, 9)
        except ProcessLookupError:
            pass
        console.close()
        for t in tails:
            t.done.set()
            t.join()
        rc_file = tmp / "rc"
        if rc_file.exists():
            rc = int(rc_file.read_text().strip() or "125")
            print(f"uml_run: guest command exited {rc} after {time.monotonic() - t0:.1f} s", file=sys.stderr)
            return rc
        sys.stderr.write((tmp / "console").read_text(errors="replace")[-4000:])
        if timed_out:
            print(f"uml_run: timeout after {args.timeout} s", file=sys.stderr)
            return 124
        print("uml_run: the guest stopped before the command finished", file=sys.stderr)
        return 125
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(Path(os.environ.get("HOME", "/root")) / ".uml" / f"uml_run-{os.getpid()}", ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
