"""Build the AUV plant FMU (FMI 2.0 or 3.0, Co-Simulation + Model Exchange) with nothing but a C compiler.

The C sources live in ``plant_fmu/`` (model.c/model.h: equations; instance.c/.h, fmi2_glue.c, fmi3_glue.c: FMI glue). The variable table ``AUV_VARIABLES`` in ``model.h`` is the
single source of truth: the C code builds its value references from it, and this module parses it
to write ``modelDescription.xml``. The FMI headers come from fmpy (``fmpy/c-code``) and are copied
into the FMU's ``sources/`` so the FMU can be rebuilt on another platform.

Public API:

* :func:`build_fmu` compiles and zips an FMU to a path of your choice.
* :func:`cached_fmu` builds on demand into a user cache directory keyed by a hash of the sources,
  the package version, the FMI version and the compiler, with a lock file and an atomic rename so
  parallel processes never see a half-written FMU.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

MODEL_IDENTIFIER = "AUVPlant"
MODEL_NAME = "AUVPlant"
C_DIR = Path(__file__).resolve().parent
MODEL_SOURCES = ("model.c", "instance.c")
GLUE = {2: "fmi2_glue.c", 3: "fmi3_glue.c"}
HEADERS_LOCAL = ("model.h", "instance.h")
FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
CFLAGS = (
    "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror",
    "-fvisibility=hidden",  # only the fmi* functions (FMI2_Export / FMI3_Export) are exported
    "-ffp-contract=off",  # no FMA contraction: same rounding as the Python reference
)
LDLIBS = ("-lm",)

#: SI base-unit exponents of every unit used in model.h (fmpy refuses undeclared units).
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "rad": {"rad": 1},
    "s": {"s": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/s": {"kg": 1, "s": -1},
    "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
    "N/s": {"kg": 1, "m": 1, "s": -3},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "kg/m3": {"kg": 1, "m": -3},
    "m2": {"m": 2},
    "1/rad": {"rad": -1},
    "1": {},
}
LOG_CATEGORIES = (
    ("logStatusError", "errors (always reported)"),
    ("logEvents", "initialization and mode changes (with logging on)"),
)


class BuildError(RuntimeError):
    """The FMU could not be built (no compiler, compile error, unsupported platform)."""


@dataclass(frozen=True)
class Variable:
    vr: int
    c_name: str
    kind: str  # AUV_STATE, AUV_DER, AUV_INPUT, AUV_MASS, AUV_DAMP, AUV_START, AUV_STEP, AUV_FORCE, AUV_ACT, ...
    start: float
    unit: str
    description: str

    @property
    def name(self) -> str:
        """The FMI name: ``der_x`` in C is ``der(x)`` in the model description."""
        if self.kind == "AUV_DER":
            return f"der({self.c_name[4:]})"
        return self.c_name


_VAR_RE = re.compile(
    r'X\(\s*(\d+),\s*(\w+),\s*(AUV_\w+),\s*([-+0-9.eE]+),\s*"([^"]*)",\s*"([^"]*)"\s*\)'
)


def variables() -> list[Variable]:
    """The variable table parsed from ``model.h`` (sorted by value reference, which is 0..N-1)."""
    text = (C_DIR / "model.h").read_text(encoding="utf-8")
    out = [
        Variable(int(m[1]), m[2], m[3], float(m[4]), m[5], m[6]) for m in _VAR_RE.finditer(text)
    ]
    out.sort(key=lambda v: v.vr)
    if [v.vr for v in out] != list(range(len(out))) or not out:
        raise BuildError("model.h: value references must be 0..N-1 without gaps")
    for v in out:
        if v.unit not in UNITS:
            raise BuildError(f"model.h: unit {v.unit!r} of {v.c_name} is not declared in build.UNITS")
    return out


def value_references() -> dict[str, int]:
    """FMI variable name -> value reference."""
    return {v.name: v.vr for v in variables()}


def fmi_header_dir() -> Path:
    import fmpy

    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise BuildError(f"FMI headers not found in {d}")
    return d


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("auv-autopilot")
    except Exception:  # not installed (running from a bare checkout)
        return "0+unknown"


def _platform_dirs() -> tuple[str, str, str]:
    """(FMI 2 binaries dir, FMI 3 binaries dir, shared-library suffix) for this machine."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if sys.platform.startswith("linux"):
        return ("linux64" if arch == "x86_64" else f"{arch}-linux"), f"{arch}-linux", ".so"
    if sys.platform == "darwin":
        return "darwin64", f"{arch}-darwin", ".dylib"
    raise BuildError(f"building the FMU is supported on Linux and macOS, not {sys.platform}")


def _source_files(fmi_version: int) -> list[Path]:
    names = (*MODEL_SOURCES, GLUE[fmi_version], *HEADERS_LOCAL)
    hdr = fmi_header_dir()
    return [C_DIR / n for n in names] + [hdr / n for n in FMI_HEADERS[fmi_version]]


def _compiler(cc: str | None) -> str:
    cc = cc or os.environ.get("CC") or "gcc"
    path = shutil.which(cc)
    if not path:
        raise BuildError(f"C compiler {cc!r} not found (install gcc or set CC)")
    return path


@functools.lru_cache(maxsize=8)
def _compiler_id(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, check=False).stdout.splitlines()[0]
    except Exception:
        return cc


def source_hash(fmi_version: int, cc: str | None = None) -> str:
    """Hash of everything that determines the binary: sources, headers, flags, version, compiler."""
    _check_version(fmi_version)
    h = hashlib.sha256()
    for f in _source_files(fmi_version):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(repr((fmi_version, CFLAGS, LDLIBS, _version(), sys.platform, platform.machine())).encode())
    h.update(_compiler_id(_compiler(cc)).encode())
    return h.hexdigest()


def _token(digest: str) -> str:
    return "{" + str(uuid.UUID(hex=digest[:32])) + "}"


def _check_version(fmi_version: int) -> None:
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")


# ------------------------------------------------------------------------------------------------
# modelDescription.xml

def _fmt(x: float) -> str:
    return repr(float(x))


def _units_xml(ind: str) -> str:
    used = sorted({v.unit for v in variables()})
    lines = [f"{ind}<UnitDefinitions>"]
    for u in used:
        base = " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
        lines.append(f'{ind}  <Unit name={quoteattr(u)}><BaseUnit {base}/></Unit>')
    lines.append(f"{ind}</UnitDefinitions>")
    return "\n".join(lines)


def _categories_xml() -> str:
    rows = "\n".join(
        f"    <Category name={quoteattr(n)} description={quoteattr(d)}/>" for n, d in LOG_CATEGORIES
    )
    return f"  <LogCategories>\n{rows}\n  </LogCategories>"


_DESCRIPTION = (
    "5-DOF underactuated AUV (surge, sway, heave, pitch, yaw; Rezazadegan et al. 2015, eq. 3) with an "
    "NED ocean-current input; fixed-step RK4 in co-simulation"
)


def _attrs(v: Variable) -> tuple[str, str, str]:
    """(causality, variability, initial) for FMI 2 and 3."""
    return {
        "AUV_STATE": ("output", "continuous", "calculated"),
        "AUV_DER": ("local", "continuous", "calculated"),
        "AUV_INPUT": ("input", "continuous", ""),
        "AUV_MASS": ("parameter", "fixed", "exact"),
        "AUV_DAMP": ("parameter", "fixed", "exact"),
        "AUV_START": ("parameter", "fixed", "exact"),
        "AUV_STEP": ("parameter", "fixed", "exact"),
        "AUV_FORCE": ("output", "discrete", "calculated"),  # changes at each step, not continuously
        "AUV_ACT": ("parameter", "fixed", "exact"),
        "AUV_SHARP": ("parameter", "fixed", "exact"),
        "AUV_FREE": ("parameter", "fixed", "exact"),
        "AUV_FIN": ("local", "discrete", "calculated"),  # the servos' deflections, readable, not outputs
    }[v.kind]


def model_description(fmi_version: int, token: str, sources: list[str]) -> str:
    """The modelDescription.xml text for FMI 2.0 or 3.0 (both interfaces)."""
    _check_version(fmi_version)
    vs = variables()
    gen = f"auv-autopilot plant_fmu {_version()}"
    exp = '  <DefaultExperiment startTime="0.0" stopTime="100.0" stepSize="0.01"/>'
    by_name = {v.c_name: v for v in vs}
    states = [v for v in vs if v.kind == "AUV_STATE"]
    ders = [v for v in vs if v.kind == "AUV_DER"]
    outputs = states + [v for v in vs if v.kind == "AUV_FORCE"]
    if fmi_version == 2:
        files = "".join(f'\n      <File name={quoteattr(s)}/>' for s in sources if s.endswith(".c"))
        src = f"\n    <SourceFiles>{files}\n    </SourceFiles>\n  "
        head = (
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_NAME}" guid="{token}"\n'
            f"  description={quoteattr(_DESCRIPTION)}\n"
            f'  generationTool="{escape(gen)}" variableNamingConvention="structured" numberOfEventIndicators="0">\n'
            f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" completedIntegratorStepNotNeeded="true"'
            f' canGetAndSetFMUstate="true" canSerializeFMUstate="true">{src}</ModelExchange>\n'
            f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"'
            f' canGetAndSetFMUstate="true" canSerializeFMUstate="true">{src}</CoSimulation>\n'
        )
        body = [_units_xml("  "), _categories_xml(), exp, "  <ModelVariables>"]
        for v in vs:
            caus, var, init = _attrs(v)
            real = f'unit="{escape(v.unit)}"'
            if v.kind == "AUV_DER":
                real += f' derivative="{by_name[v.c_name[4:]].vr + 1}"'
            if v.kind not in ("AUV_STATE", "AUV_DER", "AUV_FORCE", "AUV_FIN"):
                real += f' start="{_fmt(v.start)}"'
            init_attr = f' initial="{init}"' if init else ""
            body.append(
                f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{v.vr}" causality="{caus}"'
                f' variability="{var}"{init_attr} description={quoteattr(v.description)}>'
                f"<Real {real}/></ScalarVariable>"
            )
        body.append("  </ModelVariables>")
        body.append("  <ModelStructure>")
        body.append("    <Outputs>" + "".join(f'<Unknown index="{v.vr + 1}"/>' for v in outputs) + "</Outputs>")
        body.append("    <Derivatives>" + "".join(f'<Unknown index="{v.vr + 1}"/>' for v in ders) + "</Derivatives>")
        body.append(
            "    <InitialUnknowns>" + "".join(f'<Unknown index="{v.vr + 1}"/>' for v in outputs + ders)
            + "</InitialUnknowns>"
        )
        body.append("  </ModelStructure>")
        return head + "\n".join(body) + "\n</fmiModelDescription>\n"

    head = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="{MODEL_NAME}" instantiationToken="{token}"\n'
        f"  description={quoteattr(_DESCRIPTION)}\n"
        f'  generationTool="{escape(gen)}" variableNamingConvention="structured">\n'
        f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" needsCompletedIntegratorStep="false"'
        f' canGetAndSetFMUState="true" canSerializeFMUState="true"/>\n'
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"'
        f' canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>\n'
    )
    body = [_units_xml("  "), _categories_xml(), exp, "  <ModelVariables>"]
    body.append(
        '    <Float64 name="time" valueReference="%d" causality="independent" variability="continuous"'
        ' unit="s" description="simulation time"/>' % TIME_VR3
    )
    for v in vs:
        caus, var, init = _attrs(v)
        extra = ""
        if v.kind == "AUV_DER":
            extra += f' derivative="{by_name[v.c_name[4:]].vr}"'
        if v.kind not in ("AUV_STATE", "AUV_DER", "AUV_FORCE", "AUV_FIN"):
            extra += f' start="{_fmt(v.start)}"'
        init_attr = f' initial="{init}"' if init else ""
        body.append(
            f'    <Float64 name={quoteattr(v.name)} valueReference="{v.vr}" causality="{caus}"'
            f' variability="{var}"{init_attr} unit="{escape(v.unit)}"{extra} description={quoteattr(v.description)}/>'
        )
    body.append("  </ModelVariables>")
    body.append("  <ModelStructure>")
    body += [f'    <Output valueReference="{v.vr}"/>' for v in outputs]
    body += [f'    <ContinuousStateDerivative valueReference="{v.vr}"/>' for v in ders]
    body += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in outputs + ders]
    body.append("  </ModelStructure>")
    return head + "\n".join(body) + "\n</fmiModelDescription>\n"


#: FMI 3 value reference of the independent variable ``time`` (handled by the FMI 3 glue).
TIME_VR3 = 1000


def build_description(c_files: list[str]) -> str:
    """FMI 3 ``sources/buildDescription.xml``."""
    files = "\n".join(f"      <SourceFile name={quoteattr(f)}/>" for f in c_files)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}" description="any C99 compiler; link libm">\n'
        '    <SourceFileSet language="C99" compilerOptions="-O2 -ffp-contract=off -fvisibility=hidden">\n'
        f"{files}\n"
        "    </SourceFileSet>\n"
        '    <Library name="m" description="C math library (libm), -lm on Unix"/>\n'
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


_SOURCES_README = """AUV plant FMU sources (FMI {v}).

Rebuild the shared library for your platform with any C99 compiler, e.g.
  gcc {flags} -I. {cfiles} -o {mid}.so -lm
(Windows: cl /LD /O2 /I. {cfiles} /Fe{mid}.dll). model.c/model.h hold the equations; instance.c
and fmi{v}_glue.c are the FMI wrapper; auv_config.h holds the instantiation token of this FMU.
"""


# ------------------------------------------------------------------------------------------------
# build

def build_fmu(fmi_version: int = 2, output: str | os.PathLike[str] | None = None, *, cc: str | None = None) -> Path:
    """Compile and package the FMU; returns the path of the written ``.fmu``.

    ``output`` defaults to ``./AUVPlant-fmi<N>.fmu``. The file is written to a temporary name next to
    ``output`` and renamed into place, so readers never see a partial file.
    """
    _check_version(fmi_version)
    compiler = _compiler(cc)
    out = Path(output) if output is not None else Path.cwd() / f"{MODEL_IDENTIFIER}-fmi{fmi_version}.fmu"
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    digest = source_hash(fmi_version, cc)
    token = _token(digest)
    bin2, bin3, suffix = _platform_dirs()
    bindir = bin2 if fmi_version == 2 else bin3

    with tempfile.TemporaryDirectory(prefix="auv-fmu-build-") as tmp:
        src = Path(tmp, "sources")
        src.mkdir()
        for f in _source_files(fmi_version):
            shutil.copyfile(f, src / f.name)
        (src / "auv_config.h").write_text(
            "/* Written by plant_fmu/build.py for this FMU. */\n"
            "#ifndef AUV_CONFIG_H\n#define AUV_CONFIG_H\n"
            f'#define AUV_TOKEN "{token}"\n'
            "#endif\n",
            encoding="utf-8",
        )
        c_files = [*MODEL_SOURCES, GLUE[fmi_version]]
        lib = Path(tmp, "binaries", bindir, MODEL_IDENTIFIER + suffix)
        lib.parent.mkdir(parents=True)
        cmd = [compiler, *CFLAGS, "-I", str(src), *[str(src / c) for c in c_files], "-o", str(lib), *LDLIBS]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compilation failed ({' '.join(cmd)}):\n{proc.stderr}")
        all_sources = sorted(p.name for p in src.iterdir())
        (src / "README.txt").write_text(
            _SOURCES_README.format(
                v=fmi_version, flags=" ".join(CFLAGS), cfiles=" ".join(c_files), mid=MODEL_IDENTIFIER
            ),
            encoding="utf-8",
        )
        if fmi_version == 3:
            (src / "buildDescription.xml").write_text(build_description(c_files), encoding="utf-8")
        md = model_description(fmi_version, token, c_files if fmi_version == 2 else all_sources)
        Path(tmp, "modelDescription.xml").write_text(md, encoding="utf-8")

        fd, part = tempfile.mkstemp(prefix=out.name + ".", suffix=".part", dir=out.parent)
        os.close(fd)
        try:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
                root = Path(tmp)
                for p in sorted(root.rglob("*")):
                    if p.is_file():
                        z.write(p, p.relative_to(root).as_posix())
            os.replace(part, out)
        except BaseException:
            if os.path.exists(part):
                os.unlink(part)
            raise
    return out


def cache_dir() -> Path:
    """``$AUV_FMU_CACHE``, else ``$XDG_CACHE_HOME/auv-autopilot/fmu``, else ``~/.cache/auv-autopilot/fmu``."""
    env = os.environ.get("AUV_FMU_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base, "auv-autopilot", "fmu")


def cached_fmu(fmi_version: int = 2, *, cc: str | None = None, cache: str | os.PathLike[str] | None = None) -> Path:
    """Path of an up-to-date FMU in the cache, building it first if needed (safe across processes)."""
    _check_version(fmi_version)
    digest = source_hash(fmi_version, cc)
    d = Path(cache) if cache is not None else cache_dir()
    d = d / digest[:20]
    target = d / f"{MODEL_IDENTIFIER}-fmi{fmi_version}.fmu"
    if target.is_file():
        return target
    d.mkdir(parents=True, exist_ok=True)
    lock_path = d / f".fmi{fmi_version}.lock"
    with open(lock_path, "w") as lock:
        try:
            import fcntl

            fcntl.flock(lock, fcntl.LOCK_EX)
        except ImportError:  # no flock (Windows): the atomic rename alone keeps readers safe
            pass
        if not target.is_file():
            build_fmu(fmi_version, target, cc=cc)
    return target
