"""``auv-bench campaign``: speed of the batched closed-loop simulator, alone and on Dask workers.

The paper scenario, python plant, 100 Hz, the saturated controller with actuator limits off (the
paper's vehicle), each run with its own initial estimate factor. Three parts:

* batch sizes 1, 64 and 1024 flown in this process (one core): runs/s, the aggregate real-time
  factor (simulated seconds per wall second) and the cost per vehicle-step. The big batches fly
  shorter runs (``--durations``), which changes nothing per step;
* the campaign's task (:func:`autopilot.campaign.fly.fly_chunk`, rows included) on a Dask
  ``LocalCluster`` of 1 and then 2 single-threaded workers: runs/s and the scaling efficiency
  ``(runs/s with 2) / (2 x runs/s with 1)``;
* where the time goes: the numba compile of a clean cache and the cache load of a new process (in
  subprocesses with their own ``NUMBA_CACHE_DIR``), the per-run setup in Python, the steps;
* both controllers per vehicle-step (``us_per_vehicle_step``: ``paper`` and ``shipped``): the
  paper's law as above, and the controller the daemon ships (pre-filter with the thrusters' lag,
  current compensation, actuator-aware levels, freeze and steering priority) with actuator limits,
  the default navigation errors and thruster dynamics, 64 runs of 50 s in one batch.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from .machine import machine_info, machine_line

SIZES = (1, 64, 1024)
DEFAULT_DURATIONS = (250.0, 50.0, 10.0)  # [s] per run at each batch size


def batch_setups(n: int, duration_s: float, shipped: bool = False) -> list:
    from autopilot.sim import batch

    extra = _shipped_options if shipped else (lambda i: {})
    return [batch.prepare("paper", duration=duration_s, estimate_factor=0.4 + 1.6 * i / max(1, n - 1), **extra(i))
            for i in range(n)]


def _shipped_options(i: int) -> dict:
    """The shipped controller in the world of the robustness study (one run's options)."""
    from autopilot.core.controller import ControllerGains
    from autopilot.sim.navigation_errors import NavigationErrors, load_model
    from autopilot.sim.ocean import Current
    from plant_fmu.plant import ThrusterDynamics

    return dict(gains=ControllerGains(nav_filter_bw=4.0, actuator_lag_s=0.1), current_compensation=True,
                actuator_limits=True, current=Current(0.2, 30.0 * i), thrusters=ThrusterDynamics(0.1, (0.0, 0.0, 0.0)),
                nav_errors=NavigationErrors(load_model("default"), seed=i + 1))


def controller_costs(runs: int = 64, duration_s: float = 50.0) -> dict:
    """us per vehicle-step of the batch's steps for both controllers, the same runs otherwise."""
    from autopilot.sim import batch

    out = {}
    for name, shipped in (("paper", False), ("shipped", True)):
        batch.fly(batch_setups(1, 0.05, shipped))  # compiled code loaded first
        setups = batch_setups(runs, duration_s, shipped)
        outcomes, wall = batch.fly(setups)
        assert not any(o.failed for o in outcomes)
        out[name] = wall / sum(s.steps for s in setups) * 1e6
    return out


def batch_case(n: int, duration_s: float) -> dict:
    """Fly ``n`` runs of ``duration_s`` in one batch in this process."""
    from autopilot.sim import batch

    batch.fly(batch_setups(1, 0.05))  # load the compiled kernels first (timed separately)
    t0 = time.perf_counter()
    setups = batch_setups(n, duration_s)
    t_setup = time.perf_counter() - t0
    outcomes, wall = batch.fly(setups)
    assert not any(o.failed for o in outcomes)
    total = t_setup + wall
    steps = sum(s.steps for s in setups)
    return {"runs": n, "duration_s": duration_s, "setup_s": t_setup, "fly_s": wall,
            "runs_per_s": n / total, "aggregate_realtime_factor_per_core": n * duration_s / total,
            "us_per_vehicle_step": wall / steps * 1e6, "setup_ms_per_run": t_setup / n * 1e3}


def _chunk_spec(duration_s: float, runs: int):
    from autopilot.campaign.spec import spec_from_dict

    return spec_from_dict({"name": "bench", "runs": runs, "seed": 1, "scenario": "paper", "duration_s": duration_s,
                           "controller": {"actuator_aware": "off"},
                           "inputs": {"estimate_factor": {"uniform": [0.4, 2.0]}, "actuator_limits": False}})


def _warm(_: int) -> int:
    from autopilot.campaign.fly import fly_chunk

    fly_chunk(_chunk_spec(0.05, 1), [0])  # each worker loads the kernels once, before the timing
    return os.getpid()


def dask_case(workers: int, runs: int, chunk: int, duration_s: float) -> dict:
    """``runs`` runs in chunks of ``chunk`` on a LocalCluster of ``workers`` one-thread workers."""
    from dask.distributed import Client, LocalCluster

    from autopilot.campaign.fly import fly_chunk

    spec = _chunk_spec(duration_s, runs)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.gather([client.submit(_warm, w, pure=False, workers=[a]) for w, a in
                       enumerate(client.scheduler_info()["workers"])])
        t0 = time.perf_counter()
        ids = list(range(runs))
        futures = [client.submit(fly_chunk, spec, ids[i:i + chunk], pure=False) for i in range(0, runs, chunk)]
        rows = [r for f in futures for r in f.result()]
        wall = time.perf_counter() - t0
    assert len(rows) == runs and all(r["simulator"] == "batch" for r in rows)
    return {"workers": workers, "runs": runs, "chunk": chunk, "duration_s": duration_s, "wall_s": wall,
            "runs_per_s": runs / wall, "aggregate_realtime_factor": runs * duration_s / wall}


_COMPILE_PROBE = """
import time
t0 = time.perf_counter()
from autopilot.sim import batch
t1 = time.perf_counter()
batch.fly([batch.prepare("paper", duration=0.05)])
print(t1 - t0, time.perf_counter() - t1)
"""


def compile_times() -> dict:
    """Import and first-flight times of a clean numba cache (compile) and of the warm cache (load)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = {}
        for name in ("clean_cache", "warm_cache"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True,
                                 check=True)
            imp, first = (float(v) for v in res.stdout.split())
            out[name] = {"import_s": imp, "first_flight_s": first}
    return out


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="auv-bench campaign")
    p.add_argument("--json", action="store_true")
    p.add_argument("--durations", type=float, nargs=3, default=DEFAULT_DURATIONS, metavar=("S1", "S64", "S1024"),
                   help="run duration [s] at batch sizes 1, 64, 1024 (default: 250 50 10)")
    # enough work that a worker's start (its numba cache load, ~0.5 s) is small beside its chunks:
    # 256 runs of 20 s measured 1.4-1.7x from 1 to 2 workers (VM under load), 1024 of 50 s 1.88x (idle)
    p.add_argument("--dask-runs", type=int, default=1024, help="runs per Dask case")
    p.add_argument("--dask-chunk", type=int, default=32, help="runs per Dask task")
    p.add_argument("--dask-duration", type=float, default=50.0, help="run duration [s] in the Dask cases")
    args = p.parse_args(argv)
    result: dict = {"scenario": "paper", "plant": "python", "rate_hz": 100.0, "machine": machine_info()}
    result["compile"] = compile_times()
    result["batches"] = [batch_case(n, d) for n, d in zip(SIZES, args.durations)]
    result["dask"] = [dask_case(w, args.dask_runs, args.dask_chunk, args.dask_duration) for w in (1, 2)]
    one, two = result["dask"]
    result["speedup_2_workers"] = two["runs_per_s"] / one["runs_per_s"]
    result["scaling_efficiency_2_workers"] = result["speedup_2_workers"] / 2.0
    big = result["batches"][-1]
    result["aggregate_realtime_factor_per_core"] = big["aggregate_realtime_factor_per_core"]
    result["runs_per_s"] = {str(b["runs"]): b["runs_per_s"] for b in result["batches"]}
    result["us_per_vehicle_step"] = controller_costs()
    result["shipped_to_paper_cost"] = result["us_per_vehicle_step"]["shipped"] / result["us_per_vehicle_step"]["paper"]
    if args.json:
        print(json.dumps(result))
        return 0
    print_table(result)
    return 0


def print_table(r: dict) -> None:
    print(machine_line())
    print("batched simulator: paper scenario, python plant, 100 Hz, saturated controller, actuator limits off")
    print(f"{'batch':>6} {'run s':>7} {'runs/s':>9} {'RTF/core':>9} {'us/veh-step':>12} {'setup ms/run':>13}")
    for b in r["batches"]:
        print(f"{b['runs']:>6d} {b['duration_s']:>7.0f} {b['runs_per_s']:>9.2f} "
              f"{b['aggregate_realtime_factor_per_core']:>9.0f} {b['us_per_vehicle_step']:>12.2f} "
              f"{b['setup_ms_per_run']:>13.2f}")
    print(f"Dask LocalCluster, fly_chunk tasks of {r['dask'][0]['chunk']} runs of {r['dask'][0]['duration_s']:.0f} s:")
    for d in r["dask"]:
        print(f"  {d['workers']} worker(s): {d['runs_per_s']:.1f} runs/s, aggregate real-time factor "
              f"{d['aggregate_realtime_factor']:.0f}")
    print(f"  speed-up 1 -> 2 workers {r['speedup_2_workers']:.2f}x, "
          f"scaling efficiency {r['scaling_efficiency_2_workers']:.2f}")
    c = r["compile"]
    print(f"numba: clean cache {c['clean_cache']['first_flight_s']:.1f} s compile on the first flight "
          f"(import {c['clean_cache']['import_s']:.1f} s); warm cache {c['warm_cache']['first_flight_s']:.2f} s load "
          f"(import {c['warm_cache']['import_s']:.1f} s)")
    u = r["us_per_vehicle_step"]
    print(f"per vehicle-step, 64 runs of 50 s: paper's controller {u['paper']:.2f} us, shipped controller "
          f"{u['shipped']:.2f} us ({r['shipped_to_paper_cost']:.2f}x; limits, nav errors, thruster lag, current)")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
