"""The plant FMU builds with gcc alone, validates with fmpy, exports only fmi* and carries its sources."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from autopilot.core.params import STATE_NAMES, STATE_UNITS, VehicleParams
from plant_fmu import build

BIN = {2: "binaries/linux64/AUVPlant.so", 3: "binaries/x86_64-linux/AUVPlant.so"}


@pytest.fixture(scope="session")
def fmu_cache(tmp_path_factory):
    return tmp_path_factory.getbasetemp() / "fmu-cache"


@pytest.fixture(scope="session", params=[2, 3], ids=["fmi2", "fmi3"])
def fmu(request, fmu_cache):
    return request.param, build.cached_fmu(request.param, cache=fmu_cache)


def test_validate_fmu_reports_no_problem(fmu):
    _, path = fmu
    assert validate_fmu(str(path)) == []


def test_both_interfaces_and_capabilities(fmu):
    version, path = fmu
    md = read_model_description(str(path))
    assert md.fmiVersion == f"{version}.0"
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize


def test_variable_contract_names_units_defaults(fmu):
    version, path = fmu
    md = read_model_description(str(path))
    by = {v.name: v for v in md.modelVariables}
    for name, unit in zip(STATE_NAMES, STATE_UNITS):
        assert by[name].causality == "output" and by[name].unit == unit
        assert by[f"der({name})"].causality == "local"
        assert by[name + "0"].causality == "parameter" and by[name + "0"].unit == unit
    for name, unit in [("tau_u", "N"), ("tau_q", "N.m"), ("tau_r", "N.m"), ("current_n", "m/s"),
                       ("current_e", "m/s"), ("current_d", "m/s")]:
        assert by[name].causality == "input" and by[name].unit == unit
        assert float(by[name].start) == 0.0
    for name, value in VehicleParams().to_dict().items():
        assert by[name].causality == "parameter" and float(by[name].start) == value
    assert float(by["h"].start) == 0.0025 and by["h"].unit == "s"
    declared = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in md.modelVariables if v.unit} <= declared
    # the state derivatives point at their states (ME)
    ders = md.derivatives
    assert [d.variable.name for d in ders] == [f"der({n})" for n in STATE_NAMES]
    assert [d.variable.derivative.name for d in ders] == list(STATE_NAMES)
    forces = ["thrust_tau_u", "thrust_tau_q", "thrust_tau_r"]  # what the thrusters produce (after their lag)
    assert [o.variable.name for o in md.outputs] == list(STATE_NAMES) + forces
    assert [by[n].unit for n in forces] == ["N", "N.m", "N.m"]
    for name, unit in [("thruster_time_constant", "s"), ("thruster_rate_u", "N/s"), ("thruster_rate_q", "N.m/s"),
                       ("thruster_rate_r", "N.m/s")]:
        assert by[name].causality == "parameter" and by[name].unit == unit and float(by[name].start) == 0.0


def test_zip_carries_sources_and_build_description(fmu):
    version, path = fmu
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert BIN[version] in names
        for f in ("model.c", "model.h", "instance.c", "instance.h", f"fmi{version}_glue.c", "auv_config.h",
                  f"fmi{version}Functions.h"):
            assert f"sources/{f}" in names
        if version == 3:
            bd = ET.fromstring(z.read("sources/buildDescription.xml"))
            files = {e.get("name") for e in bd.iter("SourceFile")}
            assert files == {"model.c", "instance.c", "fmi3_glue.c"}
        else:
            md = ET.fromstring(z.read("modelDescription.xml"))
            assert {e.get("name") for e in md.find("CoSimulation").iter("File")} == {
                "model.c", "instance.c", "fmi2_glue.c"}


def test_model_c_holds_only_equations():
    import re

    for f in ("model.c", "model.h"):
        text = (build.C_DIR / f).read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        assert not re.search(r"fmi[23]", code), f"{f} must not depend on the FMI API"


def test_exports_only_fmi_symbols(fmu, tmp_path):
    version, path = fmu
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not installed")
    with zipfile.ZipFile(path) as z:
        z.extract(BIN[version], tmp_path)
    out = subprocess.run([nm, "-D", "--defined-only", str(tmp_path / BIN[version])], capture_output=True,
                         text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.strip()]
    exported = [s for s in symbols if line_type_is_code_or_data(out, s)]
    assert exported, out
    assert all(s.startswith(f"fmi{version}") for s in exported), exported
    for must in ("DoStep", "GetFMUstate" if version == 2 else "GetFMUState", "SetReal" if version == 2 else
                 "SetFloat64", "GetDerivatives" if version == 2 else "GetContinuousStateDerivatives"):
        assert f"fmi{version}{must}" in exported


def line_type_is_code_or_data(nm_out: str, sym: str) -> bool:
    for line in nm_out.splitlines():
        parts = line.split()
        if parts and parts[-1] == sym and len(parts) >= 2:
            return parts[-2] in ("T", "D", "B", "R", "W", "V")
    return False


def test_rebuild_from_the_fmus_own_sources(fmu, tmp_path):
    """A user on another machine can rebuild the binary from sources/ with one compiler call."""
    version, path = fmu
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    cfiles = ["model.c", "instance.c", f"fmi{version}_glue.c"]
    subprocess.run(["gcc", *build.CFLAGS, "-I", str(src), *[str(src / c) for c in cfiles], "-o",
                    str(tmp_path / "rebuilt.so"), "-lm"], check=True, capture_output=True)
    assert (tmp_path / "rebuilt.so").stat().st_size > 0


def test_cache_is_keyed_and_reused(fmu_cache):
    a = build.cached_fmu(2, cache=fmu_cache)
    b = build.cached_fmu(2, cache=fmu_cache)
    assert a == b and a.parent.name == build.source_hash(2)[:20]
    assert build.source_hash(2) != build.source_hash(3)
    assert read_model_description(str(a)).guid.strip("{}").replace("-", "") == build.source_hash(2)[:32]


def test_parallel_builds_do_not_race(tmp_path):
    cache = tmp_path / "c"
    with ThreadPoolExecutor(4) as ex:
        paths = list(ex.map(lambda _: build.cached_fmu(3, cache=cache), range(4)))
    assert len(set(paths)) == 1
    assert validate_fmu(str(paths[0])) == []
    leftovers = [p.name for p in paths[0].parent.iterdir() if p.name.endswith(".part")]
    assert leftovers == []


def test_cli_build(tmp_path, capsys):
    from plant_fmu.cli import main

    out = tmp_path / "sub" / "plant3.fmu"
    assert main(["build", "--fmi", "3", "-o", str(out)]) == 0
    assert out.is_file() and validate_fmu(str(out)) == []
    assert str(out) in capsys.readouterr().out
    assert read_model_description(str(out)).fmiVersion == "3.0"


def test_cli_console_script_runs(tmp_path):
    out = tmp_path / "p2.fmu"
    # the installed console script itself (pyproject's [project.scripts] entry), not the module
    exe = Path(sys.executable).with_name("auv-fmu")
    assert exe.exists(), f"{exe}: the auv-fmu console script is not installed"
    proc = subprocess.run([str(exe), "build", "-o", str(out)], capture_output=True,
                          text=True, env={**os.environ, "AUV_FMU_CACHE": str(tmp_path / "cache")})
    assert proc.returncode == 0, proc.stderr
    assert read_model_description(str(out)).fmiVersion == "2.0"


def test_compile_error_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(build, "CFLAGS", build.CFLAGS + ("-DAUV_TOKEN=1", "-Werror=unused-macros", "-Dx=("))
    with pytest.raises(build.BuildError, match="compilation failed"):
        build.build_fmu(2, tmp_path / "bad.fmu")
    assert not (tmp_path / "bad.fmu").exists()
