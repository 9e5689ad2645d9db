"""``auv-bench fmu``: cost of one plant step through the FMU, and the closed-loop real-time factor.

One "step" is what a co-simulation master does per communication step: set the 6 inputs, doStep,
get the 10 outputs. Measured per step with ``perf_counter_ns`` over many steps (median and p99, in
microseconds) for:

* ``FmuPlant`` (plant_fmu.plant): fmpy-loaded C functions, cached value references and buffers;
* the generic fmpy high-level loop (``setReal`` / ``doStep`` / ``getReal`` with Python lists);
* ``PythonPlant`` (pure Python RK4), for comparison.

``--json`` prints one JSON object (``step_median_us`` is the FmuPlant FMI 2 figure).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from typing import Any, Callable

from autopilot.benchmarks.machine import percentile


def machine_info() -> dict[str, Any]:
    """The shared machine description plus the interpreter and fmpy versions."""
    import fmpy

    from .machine import machine_info as shared

    return shared() | {"cpus": os.cpu_count(), "implementation": platform.python_implementation(),
                       "fmpy": fmpy.__version__}


def _time_steps(step: Callable[[int], None], n: int, warmup: int) -> dict[str, float]:
    for k in range(warmup):
        step(k)
    ns = time.perf_counter_ns
    samples = []
    for k in range(n):
        t0 = ns()
        step(k)
        samples.append((ns() - t0) / 1000.0)
    samples.sort()
    return {
        "median_us": statistics.median(samples),
        "p99_us": percentile(samples, 99.0),
        "mean_us": statistics.fmean(samples),
        "min_us": samples[0],
        "steps": n,
    }


def _inputs(k: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    t = 0.01 * k
    return (300.0 + 100.0 * math.sin(0.3 * t), 5.0 * math.sin(0.5 * t), 20.0 * math.cos(0.2 * t)), (0.1, 0.0, 0.0)


def bench_fmu_plant(fmi_version: int, n: int, dt: float, warmup: int) -> dict[str, float]:
    from autopilot.core.params import VehicleParams
    from plant_fmu.plant import FmuPlant

    plant = FmuPlant(VehicleParams(), (0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0), fmi_version=fmi_version)
    try:
        def step(k: int) -> None:
            tau, cur = _inputs(k)
            plant.set_inputs(tau, cur)
            plant.step(dt)

        return _time_steps(step, n, warmup)
    finally:
        plant.close()


def bench_fmpy_api(fmi_version: int, n: int, dt: float, warmup: int) -> dict[str, float]:
    """The textbook fmpy loop: high-level setReal/doStep/getReal with Python lists."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    from autopilot.core.params import STATE_NAMES
    from plant_fmu.build import cached_fmu

    path = str(cached_fmu(fmi_version))
    md = read_model_description(path)
    unzipdir = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    in_vr = [vr[n] for n in ("tau_u", "tau_q", "tau_r", "current_n", "current_e", "current_d")]
    out_vr = [vr[n] for n in STATE_NAMES]
    cls = FMU2Slave if fmi_version == 2 else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
    fmu.instantiate()
    if fmi_version == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    set_, get_ = (fmu.setReal, fmu.getReal) if fmi_version == 2 else (fmu.setFloat64, fmu.getFloat64)
    clock = [0.0]
    try:
        def step(k: int) -> None:
            tau, cur = _inputs(k)
            set_(in_vr, [*tau, *cur])
            fmu.doStep(clock[0], dt)
            clock[0] += dt
            get_(out_vr)

        return _time_steps(step, n, warmup)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        import shutil

        shutil.rmtree(unzipdir, ignore_errors=True)


def bench_python_plant(n: int, dt: float, warmup: int) -> dict[str, float]:
    from autopilot.core.dynamics import PythonPlant
    from autopilot.core.params import VehicleParams

    plant = PythonPlant(VehicleParams(), (0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0))

    def step(k: int) -> None:
        tau, cur = _inputs(k)
        plant.set_inputs(tau, cur)
        plant.step(dt)

    return _time_steps(step, n, warmup)


def closed_loop_realtime_factor() -> float:
    """Real-time factor of the paper scenario, saturated controller, FMU plant, 100 Hz (``auv-sim run``)."""
    from autopilot.sim.harness import run_scenario

    result = run_scenario("paper", controller="saturated", plant="fmu", rate_hz=100.0)
    return float(result.summary["realtime_factor"])


def closed_loop_split(duration_s: float = 60.0) -> dict[str, float]:
    """Median cost [us] of each part of one closed-loop control step (paper scenario, FMU plant).

    The same loop as ``autopilot.sim.harness.run_scenario``, each part timed on its own: the
    controller step (adaptation and derivatives included), the reference generator step, and the
    fmpy set-inputs + doStep + get-outputs; ``other_us`` is the rest of the harness (recording).
    """
    import time

    from autopilot.core.controller import AdaptiveController
    from autopilot.sim.harness import REFERENCE_MAX_STEP_S, make_plant
    from autopilot.sim.scenarios import get_scenario

    sc = get_scenario("paper")
    ctrl = AdaptiveController(sc.nominal, None, "saturated", sc.estimate_factor)
    ref_gen = sc.make_reference(max_step=REFERENCE_MAX_STEP_S)
    plant = make_plant("fmu", sc)
    clock = time.perf_counter_ns
    parts: dict[str, list[float]] = {"controller_us": [], "reference_us": [], "fmpy_us": []}
    ref, state, dt = ref_gen.sample(), plant.state, 0.01
    try:
        for _ in range(int(duration_s / dt)):
            t0 = clock()
            out = ctrl.step(state, ref, dt)
            t1 = clock()
            plant.set_inputs((out.tau_u, out.tau_q, out.tau_r))
            state = plant.step(dt)
            t2 = clock()
            ref = ref_gen.step(dt)
            t3 = clock()
            parts["controller_us"].append((t1 - t0) / 1e3)
            parts["fmpy_us"].append((t2 - t1) / 1e3)
            parts["reference_us"].append((t3 - t2) / 1e3)
    finally:
        plant.close()
    return {k: percentile(v, 50) for k, v in parts.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-bench fmu", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="timed steps per case (default 20000)")
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--dt", type=float, default=0.01, help="communication step [s] (default 0.01 = 4 RK4 sub-steps)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ap.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop real-time factor")
    args = ap.parse_args(argv if argv is not None else [])
    if args.steps < 1:
        ap.error("--steps must be >= 1")

    info = machine_info()
    cases = {
        "FmuPlant FMI 2 (fmpy, cached refs)": bench_fmu_plant(2, args.steps, args.dt, args.warmup),
        "FmuPlant FMI 3 (fmpy, cached refs)": bench_fmu_plant(3, args.steps, args.dt, args.warmup),
        "fmpy setReal/doStep/getReal FMI 2": bench_fmpy_api(2, args.steps, args.dt, args.warmup),
        "fmpy setFloat64/doStep/getFloat64 FMI 3": bench_fmpy_api(3, args.steps, args.dt, args.warmup),
        "PythonPlant (pure Python RK4)": bench_python_plant(args.steps, args.dt, args.warmup),
    }
    rtf = None if args.no_closed_loop else closed_loop_realtime_factor()
    split = None if args.no_closed_loop else closed_loop_split()
    keys = list(cases)
    result = {
        "benchmark": "fmu",
        "dt_s": args.dt,
        "substeps_per_step": max(1, math.ceil(args.dt / 0.0025 - 1e-9)),
        "step_median_us": cases[keys[0]]["median_us"],
        "step_p99_us": cases[keys[0]]["p99_us"],
        "fmi3_step_median_us": cases[keys[1]]["median_us"],
        "fmpy_api_step_median_us": cases[keys[2]]["median_us"],
        "python_plant_step_median_us": cases[keys[4]]["median_us"],
        "cases": cases,
        "closed_loop_realtime_factor": rtf,
        "closed_loop_split_us": split,
        "machine": info,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"Plant FMU step cost: set inputs + doStep + get outputs, dt = {args.dt} s "
          f"({result['substeps_per_step']} RK4 sub-steps), {args.steps} steps")
    print(f"CPU: {info['cpu']} ({info['cpus']} cpus)   Python {info['python']} ({info['implementation']})   "
          f"fmpy {info['fmpy']}")
    print(f"{'case':44s} {'median us':>10s} {'p99 us':>10s} {'mean us':>10s}")
    for name, c in cases.items():
        print(f"{name:44s} {c['median_us']:10.2f} {c['p99_us']:10.2f} {c['mean_us']:10.2f}")
    print("closed-loop real-time factor (paper, saturated, FMU, 100 Hz): "
          + ("skipped" if rtf is None else f"{rtf:.1f}x"))
    if split:
        total = sum(split.values())
        print("one closed-loop step, medians: " + ", ".join(
            f"{k[:-3]} {v:.1f} us ({100 * v / total:.0f} %)" for k, v in split.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
