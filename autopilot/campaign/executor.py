"""Fly a campaign on Dask: chunks of runs as tasks, each chunk's rows written as it comes back.

By default a ``LocalCluster`` of worker processes (one thread each; as many as the machine has
cores) bound to 127.0.0.1; ``scheduler="tcp://HOST:8786"`` uses an existing cluster instead. A
worker that dies costs its chunk, which the scheduler gives to another worker; the rows are
written by this process only, once per chunk that completes, so no run is lost or counted twice.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pyarrow as pa

from .fly import fly_chunk
from .results import chunks, done_run_ids, merge, prepare_dir, write_part
from .spec import CampaignSpec

#: Auto chunking: about this many tasks per worker (balance against a lost chunk's cost) ...
TASKS_PER_WORKER = 4
#: ... and at most this many runs per chunk.
MAX_AUTO_CHUNK = 50


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """A ``distributed.Client`` on ``scheduler``, or on a fresh local cluster of ``workers`` processes."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    # The scheduler's HTTP server (health and metrics) runs even without a dashboard; on a free port
    # rather than the fixed 8787, so campaigns side by side do not collide.
    with LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                      silence_logs=logging.ERROR) as cluster:
        with Client(cluster) as client:
            yield client


def auto_chunk_size(missing: int, workers: int) -> int:
    return max(1, min(MAX_AUTO_CHUNK, math.ceil(missing / (TASKS_PER_WORKER * max(1, workers)))))


def run_campaign(spec: CampaignSpec, out: Path, workers: int | None = None, scheduler: str | None = None,
                 progress: "Progress | None" = None, report: bool = False) -> pa.Table:
    """Fly the runs of ``spec`` missing from ``out`` and return the merged results table; with
    ``report``, write report.html too, its worst runs re-flown on the same cluster."""
    out = Path(out)
    prepare_dir(out, spec)
    done = done_run_ids(out)
    missing = [i for i in range(spec.runs) if i not in done]
    if not missing and not report:
        return merge(out, spec)
    with dask_client(workers, scheduler) as client:
        if missing:
            fly_missing(client, spec, out, missing, progress)
        table = merge(out, spec)
        if report:
            from .report import write_report

            write_report(out, client=client)
    return table


def fly_missing(client, spec: CampaignSpec, out: Path, missing: list[int], progress: "Progress | None") -> None:
    from distributed import as_completed

    n_workers = len(client.scheduler_info()["workers"])
    size = spec.chunk_size or auto_chunk_size(len(missing), n_workers)
    # pure=False: every chunk is its own task even if one with the same ids was submitted before
    futures = {client.submit(fly_chunk, spec, ids, pure=False): ids for ids in chunks(missing, size)}
    if progress is not None:
        progress.start(spec.runs, spec.runs - len(missing))
    lost: list[tuple[list[int], BaseException]] = []
    for fut in as_completed(futures):
        try:
            rows = fut.result()
        except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the chunk's workers kept dying
            lost.append((futures[fut], exc))  # its runs stay missing, so the next `run` retries them
            continue
        write_part(out, spec, rows)
        fut.release()
        if progress is not None:
            progress.advance(len(rows))
    if progress is not None:
        progress.finish()
    if lost:
        ids = sorted(i for chunk, _ in lost for i in chunk)
        raise ChunksLost(f"{len(ids)} runs not flown ({type(lost[0][1]).__name__}: {lost[0][1]}); "
                         f"run ids {ids[:10]}{' ...' if len(ids) > 10 else ''}; the same command retries them")


class ChunksLost(RuntimeError):
    """Some chunks failed as tasks (not as runs: a run's own error is its row's ``failure``)."""


class Progress:
    """Runs done, runs/s and time left on one terminal line (a line per 10 % when not a terminal)."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr  # looked up now: it may have been replaced
        self.tty = self.stream.isatty()

    def start(self, total: int, already: int) -> None:
        self.total, self.done, self.already = total, already, already
        self.t0 = time.monotonic()
        self._next_report = already + max(1, total // 10)
        self._draw()

    def advance(self, n: int) -> None:
        self.done += n
        if self.tty or self.done >= self._next_report or self.done == self.total:
            self._next_report = self.done + max(1, self.total // 10)
            self._draw()

    def finish(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        flown = self.done - self.already
        rate = flown / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        eta = f"{left:6.0f} s left" if math.isfinite(left) else "     ? s left"
        return f"[{bar}] {self.done}/{self.total} runs  {rate:6.2f} runs/s  {eta}"

    def _draw(self) -> None:
        self.stream.write(("\r" if self.tty else "") + self.line() + ("" if self.tty else "\n"))
        self.stream.flush()
