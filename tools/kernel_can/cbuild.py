"""Small C helpers built from source by the machine's own compiler, cached by content."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent


def cache_dir() -> Path:
    """``$AUV_KERNEL_CAN_CACHE``, else ``$XDG_CACHE_HOME/auv-autopilot/kernel-can`` (~/.cache by default)."""
    if os.environ.get("AUV_KERNEL_CAN_CACHE"):
        return Path(os.environ["AUV_KERNEL_CAN_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "auv-autopilot" / "kernel-can"


def build(source: str, output: str, flags: list[str]) -> Path:
    """Compile ``HERE/source`` with ``flags`` into the cache as ``output``; reused while unchanged.

    The cache key is the source, the flags and the compiler's version, so an edited shim or a new
    compiler rebuilds. Raises RuntimeError with the compiler's message if the build fails.
    """
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise RuntimeError("no C compiler (gcc or cc) to build " + source)
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    key = hashlib.sha256((HERE / source).read_bytes() + repr(flags).encode() + version.encode()).hexdigest()[:16]
    target = cache_dir() / key / output
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + f".tmp{os.getpid()}")
    res = subprocess.run([cc, *flags, "-o", str(tmp), str(HERE / source)], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{cc} could not build {source}: {res.stderr.strip()[-500:]}")
    tmp.replace(target)   # atomic: a concurrent runner sees the old state or the whole binary
    return target
