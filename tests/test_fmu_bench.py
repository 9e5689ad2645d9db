"""The FMU benchmark module runs and reports what `auv-bench fmu` promises; the README example runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import plant_fmu
from autopilot.benchmarks import fmu as bench


def test_bench_json(capsys):
    assert bench.main(["--json", "--steps", "300", "--warmup", "20", "--no-closed-loop"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 0.0 < out["step_median_us"] <= out["step_p99_us"]
    assert out["fmpy_api_step_median_us"] > 0 and out["python_plant_step_median_us"] > 0
    assert out["closed_loop_realtime_factor"] is None
    assert out["machine"]["python"] == sys.version.split()[0] and out["machine"]["cpu"]
    assert out["substeps_per_step"] == 4


def test_bench_table(capsys):
    assert bench.main(["--steps", "100", "--warmup", "5", "--no-closed-loop"]) == 0
    text = capsys.readouterr().out
    assert "median us" in text and "CPU:" in text and "Python" in text and "FmuPlant FMI 2" in text


def test_closed_loop_figures_come_from_the_real_loop():
    """The real harness and FMU: the closed loop runs faster than real time, and the split adds up."""
    assert bench.closed_loop_realtime_factor() > 1.0
    split = bench.closed_loop_split(duration_s=2.0)
    assert set(split) == {"controller_us", "reference_us", "fmpy_us"}
    assert all(0.0 < v < 10_000.0 for v in split.values())
    assert split["controller_us"] > split["fmpy_us"]  # 3 virtual-control evaluations vs one C doStep


def test_standalone_fmpy_example(tmp_path):
    fmu = plant_fmu.build_fmu(2, tmp_path / "AUVPlant.fmu")
    example = Path(plant_fmu.__file__).with_name("example_fmpy.py")
    proc = subprocess.run([sys.executable, str(example), str(fmu)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("t=20.00 s")
    x = float(proc.stdout.split("x=")[1].split()[0])
    assert x > 4.0  # moved forward (and drifted north with the current)
