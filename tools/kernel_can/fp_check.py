#!/usr/bin/env python3
"""Floating point that must come out the same inside a guest as on the host.

    python tools/kernel_can/fp_check.py      # prints one JSON object: {"thread-0": "<sha256>", ...}

A guest kernel that restores a process's FPU/SIMD registers wrongly after a context switch (the
failure mode of User-Mode Linux on hosts with a larger XSAVE area than it knows) corrupts floating
point silently. This workload forces context switches while registers are live: three threads and
two processes run at once, each iterating a chaotic map in pure Python floats (SSE registers) and
numpy element-wise arithmetic over long arrays (AVX/AVX-512 registers where the CPU has them), and
hashes every intermediate result. Only correctly rounded IEEE operations are used (+, -, *, /,
sqrt), so the digests do not depend on which SIMD kernels the CPU offers: any difference between
the host's digests and the guest's is a broken register restore, not a different libm.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import sys
import threading
import time

ROUNDS = 60
ARRAY_LEN = 4096


def _workload(seed: int) -> str:
    """A digest of ROUNDS rounds of float work seeded by ``seed``; yields the CPU between rounds."""
    import numpy as np

    digest = hashlib.sha256()
    x = 0.1 + seed * 1e-3
    arr = np.linspace(0.5, 1.5, ARRAY_LEN) + seed
    for _ in range(ROUNDS):
        for _ in range(2000):
            x = 3.9 * x * (1.0 - x)          # logistic map: any bit flip grows to a different orbit
        arr = np.sqrt(arr * arr + x) / (1.0 + x) - 0.25 * arr
        digest.update(struct.pack("<d", x))
        digest.update(arr.tobytes())
        time.sleep(0)                         # hand the CPU over while registers are live
    return digest.hexdigest()


def _thread_digests(out: dict[str, str]) -> list[threading.Thread]:
    def work(i: int) -> None:
        out[f"thread-{i}"] = _workload(i)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    return threads


def _fork_workload(seed: int) -> tuple[int, int]:
    """Start ``_workload(seed)`` in a child process; (pid, read end of the pipe it answers on).

    Plain fork and a pipe rather than multiprocessing: a guest may have no POSIX semaphores.
    """
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            os.write(w, _workload(seed).encode())
        finally:
            os._exit(0)
    os.close(w)
    return pid, r


def digests() -> dict[str, str]:
    """The digests of 3 threads and 2 processes run concurrently, keyed by worker name."""
    out: dict[str, str] = {}
    children = [_fork_workload(seed) for seed in (10, 11)]
    threads = _thread_digests(out)
    for t in threads:
        t.join()
    for i, (pid, r) in enumerate(children):
        with os.fdopen(r, "rb") as fh:
            out[f"process-{i}"] = fh.read().decode()
        os.waitpid(pid, 0)
    return dict(sorted(out.items()))


if __name__ == "__main__":
    json.dump(digests(), sys.stdout)
    sys.stdout.write("\n")
