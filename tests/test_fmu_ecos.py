"""A second, independent FMI master (ecos, PyPI ecospy) loads and simulates the plant FMU.

Needs the Debian package ``libtbb12`` (the ecos binary links libtbb.so.12). On CI (``CI`` set) a
missing ecos or libtbb is a failure; elsewhere the test is skipped with the reason.
"""

from __future__ import annotations

import csv
import os
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest

from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import STATE_NAMES, VehicleParams
from plant_fmu import build
from tests.ci_required import need

STEP = 1e-3
STOP = 10.0
#: (time [s], {input: value}) applied by the scenario; inputs hold their value until changed
ACTIONS = [
    (0.0, {"tau_u": 500.0}),
    (2.0, {"tau_r": 100.0, "current_n": 0.3}),
    (4.0, {"tau_q": -30.0}),
    (6.0, {"current_e": -0.2, "current_d": 0.05}),
    (8.0, {"tau_r": -80.0, "tau_u": 200.0}),
]
INPUTS = ("tau_u", "tau_q", "tau_r", "current_n", "current_e", "current_d")


def _need(reason: str):
    need(reason)


@pytest.fixture(scope="module")
def ecos(tmp_path_factory) -> Path:
    try:
        import ecospy
    except ImportError:
        _need("ecospy is not installed (pip install ecospy)")
    exe = Path(ecospy.__file__).resolve().parent / "binaries" / "ecos"
    if not exe.is_file():
        _need(f"no ecos binary in {exe.parent}")
    if not os.access(exe, os.X_OK):  # pip installs it without its run bit
        try:
            exe.chmod(exe.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        except OSError:
            copy = tmp_path_factory.mktemp("ecos-bin")
            shutil.copytree(exe.parent, copy, dirs_exist_ok=True)
            exe = copy / "ecos"
            exe.chmod(0o755)
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True)
    if proc.returncode != 0:
        _need(f"ecos does not run (apt-get install -y libtbb12?): {proc.stderr.strip()}")
    return exe


def scenario_xml() -> str:
    acts = []
    for t, values in ACTIONS:
        vs = "".join(f'<ecos:variable id="instance::{k}"><ecos:real value="{v!r}"/></ecos:variable>'
                     for k, v in values.items())
        acts.append(f'  <ecos:action t="{t!r}">{vs}</ecos:action>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ecos:Scenario xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/ScenarioConfig">\n'
            + "\n".join(acts) + "\n</ecos:Scenario>\n")


def python_reference() -> np.ndarray:
    """States at t = k * STEP, k = 0..N, with the scenario's inputs held from their action time."""
    plant = PythonPlant(VehicleParams(), [0.0] * 10)
    n = int(round(STOP / STEP))
    at = {int(round(t / STEP)): v for t, v in ACTIONS}
    inputs = dict.fromkeys(INPUTS, 0.0)
    out = [plant.state]
    for k in range(n):
        if k in at:
            inputs.update(at[k])
        plant.set_inputs([inputs[i] for i in INPUTS[:3]], [inputs[i] for i in INPUTS[3:]])
        out.append(plant.step(STEP))
    return np.array(out)


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return python_reference()


@pytest.mark.parametrize("version", [2, 3])
def test_ecos_simulates_the_fmu_like_python(ecos, reference, version, tmp_path, tmp_path_factory):
    fmu = build.cached_fmu(version, cache=tmp_path_factory.getbasetemp() / "fmu-cache")
    shutil.copyfile(fmu, tmp_path / "AUVPlant.fmu")
    (tmp_path / "scenario.xml").write_text(scenario_xml())
    proc = subprocess.run(
        [str(ecos), "simulate", "--path", "AUVPlant.fmu", "--stopTime", str(STOP), "--stepSize", str(STEP),
         "--scenarioConfig", "scenario.xml", "--noParallel", "-l", "warn"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = tmp_path / "AUVPlant.csv"
    assert out.is_file(), proc.stdout
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh, skipinitialspace=True))
    header = [h.strip() for h in rows[0]]
    col = {name: header.index(f"instance::{name}[REAL]") for name in (*STATE_NAMES, *INPUTS)}
    data = np.array([[float(r[col[n]]) for n in STATE_NAMES] for r in rows[1:]])
    times = np.array([float(r[header.index("time")]) for r in rows[1:]])
    assert len(data) == len(reference) == 10001
    np.testing.assert_allclose(times, np.arange(len(data)) * STEP, atol=1e-9)
    # the CSV has 6 decimals; the run is far from trivial (18 m travelled, u up to ~4.8 m/s, psi +2.9 rad)
    np.testing.assert_allclose(data, reference, atol=1.5e-6, rtol=0)
    span = np.ptp(reference, axis=0)
    assert span[0] > 10.0 and span[4] > 1.0 and span[5] > 3.0 and span[3] > 0.1
    # ecos really applied the scenario's inputs
    last = rows[-1]
    assert float(last[col["tau_r"]]) == -80.0 and float(last[col["current_e"]]) == -0.2
