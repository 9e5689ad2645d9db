"""The package's shape: imports run in one direction (no cycles), read from the source itself."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("autopilot", "mission", "plant_fmu")


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path, packages=PACKAGES) -> dict[str, set[str]]:
    """module -> the modules of ``packages`` it imports, anywhere in its body (lazy imports count)."""
    files = {module_name(p, root): p for pkg in packages for p in (root / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            for target in _targets(node, mod, is_pkg):
                if target in files and target != mod:
                    graph[mod].add(target)
                elif target.rpartition(".")[0] in files and target.rpartition(".")[0] != mod:
                    graph[mod].add(target.rpartition(".")[0])   # from pkg import name (not a module)
    return graph


def _targets(node, mod: str, is_pkg: bool) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = mod.split(".") if is_pkg else mod.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        return [f"{prefix}.{a.name}" for a in node.names] or [prefix]
    return []


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_packages_import_without_cycles():
    found = cycles(import_graph(REPO))
    assert found == [], f"import cycles: {found}"


#: What a vehicle's daemon must not depend on, directly or through anything it imports: the
#: simulator, the campaigns and the benchmarks (a vehicle flies without them).
DAEMON_MUST_NOT_REACH = ("autopilot.sim", "autopilot.campaign", "autopilot.benchmarks")


def reachable(graph: dict[str, set[str]], starts) -> set[str]:
    """Every module imported, directly or transitively, by the modules ``starts``."""
    seen: set[str] = set()
    todo = list(starts)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return seen


def daemon_reaches(root: Path, packages=PACKAGES) -> list[str]:
    """``"module -> target"`` for each import, on a path from the daemon, into what it must not reach."""
    graph = import_graph(root, packages)
    daemon = [m for m in graph if m == "autopilot.daemon" or m.startswith("autopilot.daemon.")]
    reached = reachable(graph, daemon)
    bad = lambda t: any(t == p or t.startswith(p + ".") for p in DAEMON_MUST_NOT_REACH)  # noqa: E731
    return sorted(f"{m} -> {t}" for m in reached for t in graph[m] if bad(t) and not bad(m))


def test_the_daemon_does_not_import_the_simulator_campaigns_or_benchmarks():
    found = daemon_reaches(REPO)
    assert found == [], "the daemon depends on:\n" + "\n".join(found)


def test_the_daemon_rule_finds_a_planted_import(tmp_path):
    for pkg in ("autopilot", "autopilot/daemon", "autopilot/core", "autopilot/benchmarks"):
        (tmp_path / pkg).mkdir(parents=True, exist_ok=True)
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "autopilot/daemon/timing.py").write_text("from autopilot.core.stats import percentile\n")
    (tmp_path / "autopilot/core/stats.py").write_text("def percentile():\n    from autopilot.benchmarks import machine\n")
    (tmp_path / "autopilot/benchmarks/machine.py").write_text("")
    assert daemon_reaches(tmp_path, ("autopilot",)) == ["autopilot.core.stats -> autopilot.benchmarks.machine"]


def test_the_checker_finds_a_planted_cycle(tmp_path):
    pkg = tmp_path / "autopilot" / "sim"
    pkg.mkdir(parents=True)
    (tmp_path / "autopilot" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text("from . import sil\n")
    (pkg / "sil.py").write_text("def f():\n    from .cli import ProgressBar\n")   # lazy, still a cycle
    (pkg / "plots.py").write_text("from autopilot.sim.sil import f\n")
    assert cycles(import_graph(tmp_path, ("autopilot",))) == [["autopilot.sim.cli", "autopilot.sim.sil"]]


#: What the pilot may take from the core's guidance: its value types. Everything it flies goes through
#: the pilot's guidance interface, ``autopilot/daemon/guidance.py`` (a plan or a target in, a
#: reference and progress out), so the nav state enters the guidance in one place.
PILOT_GUIDANCE_TYPES = frozenset({"GuidanceSettings", "Waypoint"})
CORE_GUIDANCE_MODULES = ("autopilot.core.guidance", "autopilot.core.flyby", "autopilot.core.loiter")


def pilot_reaches_into_guidance(root: Path) -> list[str]:
    """``"line: what"`` for each import of the pilot into the core guidance beyond its value types."""
    tree = ast.parse((root / "autopilot/daemon/pilot.py").read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        for target in _targets(node, "autopilot.daemon.pilot", False):
            module, _, name = target.rpartition(".")
            whole = target in CORE_GUIDANCE_MODULES  # the module itself
            beyond = module in CORE_GUIDANCE_MODULES and (module != CORE_GUIDANCE_MODULES[0]
                                                          or name not in PILOT_GUIDANCE_TYPES)
            if whole or beyond:
                found.append(f"{node.lineno}: {target}")
    return found


def test_the_pilot_flies_through_its_guidance_interface():
    found = pilot_reaches_into_guidance(REPO)
    assert found == [], "autopilot/daemon/pilot.py reaches into the core guidance:\n" + "\n".join(found)


def test_the_guidance_rule_finds_a_planted_import(tmp_path):
    (tmp_path / "autopilot/daemon").mkdir(parents=True)
    (tmp_path / "autopilot/daemon/pilot.py").write_text(
        "from autopilot.core.guidance import GuidanceSettings, Waypoint, WaypointGuidance\n"
        "def f():\n    from autopilot.core import loiter\n    import autopilot.core.flyby\n")
    assert pilot_reaches_into_guidance(tmp_path) == ["1: autopilot.core.guidance.WaypointGuidance",
                                                    "3: autopilot.core.loiter", "4: autopilot.core.flyby"]


#: Folders whose every module keeps to a line budget: the MAVLink package is a file per microservice,
#: each under 400 lines (a file that grows past it has two services in it, or a seam to split on).
LINE_BUDGETS = {"autopilot/links/mavlink": 400}


def over_budget(root: Path, budgets=LINE_BUDGETS) -> list[str]:
    """``"file: N lines (budget B)"`` for each module of a budgeted folder that is longer than its budget."""
    found = []
    for folder, budget in budgets.items():
        for path in sorted((root / folder).rglob("*.py")):
            n = len(path.read_text(encoding="utf-8").splitlines())
            if n > budget:
                found.append(f"{path.relative_to(root).as_posix()}: {n} lines (budget {budget})")
    return found


def test_the_mavlink_package_keeps_to_its_line_budget():
    found = over_budget(REPO)
    assert found == [], "over budget:\n" + "\n".join(found)


def test_the_line_budget_finds_a_planted_long_module(tmp_path):
    pkg = tmp_path / "autopilot" / "links" / "mavlink"
    pkg.mkdir(parents=True)
    (pkg / "short.py").write_text("x = 1\n" * 400)
    (pkg / "long.py").write_text("x = 1\n" * 401)
    assert over_budget(tmp_path) == ["autopilot/links/mavlink/long.py: 401 lines (budget 400)"]


# --- the pure core -----------------------------------------------------------------------------------
#: Top-level modules a core module must not import: files, OS and processes, sockets, serialisation
#: formats, clocks, threads, process-wide randomness, and the links' libraries.
CORE_FORBIDDEN_IMPORTS = frozenset({
    "asyncio", "builtins", "can", "concurrent", "csv", "datetime", "fmpy", "glob", "http", "importlib",
    "io", "json", "logging", "mcap", "multiprocessing", "os", "pathlib", "pickle", "pymavlink", "random",
    "select", "selectors", "shelve", "shutil", "signal", "socket", "sqlite3", "ssl", "subprocess", "sys",
    "tempfile", "threading", "time", "urllib", "yaml",
})
#: Built-in functions that read or write a stream, or import by name (which would dodge the import rule).
CORE_FORBIDDEN_CALLS = frozenset({"open", "print", "input", "breakpoint", "exec", "eval", "__import__"})
#: numpy's file functions (``np.load`` ...); ``x.tofile`` is refused on any object.
NUMPY_FILE_FUNCTIONS = frozenset({"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt",
                                  "genfromtxt", "fromfile", "memmap"})


#: The one exception, by file and bound name: the compiled law links libm's ``pow`` under a name
#: LLVM does not rewrite (``autopilot/core/law/numerics.py``), so that its ``x ** y`` is CPython's.
#: That binding is linker state made once at import, not state of the law.
CORE_LINKER_GLUE = {"autopilot/core/law/numerics.py": ("_LIBM", "llvmlite.binding.add_symbol", "py_pow")}


def core_impurities(root: Path, package: str = "autopilot/core") -> list[str]:
    """``"file:line: what"`` for every breach of the core's rules in ``root/package``.

    The rules (the core is plain values in, plain values out):

    * **no I/O**: no import of a module of :data:`CORE_FORBIDDEN_IMPORTS` (anywhere in the file,
      lazy imports count), no call of a built-in of :data:`CORE_FORBIDDEN_CALLS`, no numpy file
      function. Files are read at the edges (``autopilot/vehicle_files.py``, the daemon config,
      the scenario loader) and the core gets the values.
    * **no module-level mutable state**: a module binds at its top level only immutable constants:
      literals (numbers, strings, bytes, booleans, None), tuples of them, arithmetic on them or on
      names, ``range(...)`` (unpacked into names), type aliases (a subscripted name such as
      ``tuple[float, ...]``), and ``__all__``. Anything else bound there (a dict, list or set
      literal or comprehension, any other call, a bare name) is refused, as is any other top-level
      statement that runs code (a call such as ``CACHE.update(...)``, a loop), and a ``global``
      statement anywhere: state the core needs lives in objects the caller holds.
    """
    found: list[str] = []
    for path in sorted((root / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        where = path.relative_to(root).as_posix()
        glue = CORE_LINKER_GLUE.get(where, ())
        found += [f"{where}:{line}: {what}" for line, what in _io_uses(tree) + _module_state(tree.body)
                  if not any(f": {name}" in what or f"level: {name}(" in what for name in glue)]
    return found


def _io_uses(tree: ast.Module) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, f"imports {a.name}") for a in node.names
                    if a.name.partition(".")[0] in CORE_FORBIDDEN_IMPORTS]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module.partition(".")[0] in CORE_FORBIDDEN_IMPORTS:
                out.append((node.lineno, f"imports {node.module}"))
        elif isinstance(node, ast.Call):
            fn = node.func
            if isinstance(fn, ast.Name) and fn.id in CORE_FORBIDDEN_CALLS:
                out.append((node.lineno, f"calls {fn.id}()"))
            elif isinstance(fn, ast.Attribute) and (fn.attr == "tofile" or (
                    fn.attr in NUMPY_FILE_FUNCTIONS and isinstance(fn.value, ast.Name)
                    and fn.value.id in ("np", "numpy"))):
                out.append((node.lineno, f"calls {ast.unparse(fn)}()"))
        elif isinstance(node, ast.Global):
            out.append((node.lineno, f"global {', '.join(node.names)}"))
    return out


def _module_state(body: list[ast.stmt]) -> list[tuple[int, str]]:
    out = []
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue   # a docstring
        if isinstance(node, ast.If):   # e.g. if TYPE_CHECKING: imports
            out += _module_state(node.body) + _module_state(node.orelse)
            continue
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign):
            if node.value is None:
                continue   # a bare annotation binds nothing
            targets, value = [node.target], node.value
        else:
            out.append((node.lineno, f"runs code at module level: {ast.unparse(node)[:60]}"))
            continue
        names = [t.id for t in targets if isinstance(t, ast.Name)]
        if names == ["__all__"] or _immutable(value) or _range_unpacked(targets, value):
            continue
        out.append((node.lineno, f"module-level mutable state: {ast.unparse(targets[0])} = {ast.unparse(value)[:40]}"))
    return out


def _immutable(value: ast.expr) -> bool:
    if isinstance(value, ast.Constant):
        return True
    if isinstance(value, ast.Tuple):
        return all(_immutable(v) for v in value.elts)
    if isinstance(value, ast.UnaryOp):
        return _immutable(value.operand) or isinstance(value.operand, ast.Name)
    if isinstance(value, ast.BinOp):
        return all(_immutable(v) or isinstance(v, ast.Name) for v in (value.left, value.right))
    return isinstance(value, ast.Subscript) and isinstance(value.value, ast.Name)   # a type alias


def _range_unpacked(targets: list[ast.expr], value: ast.expr) -> bool:
    return (isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "range"
            and all(isinstance(t, ast.Tuple) for t in targets))


def test_the_core_does_no_io_and_holds_no_module_state():
    found = core_impurities(REPO)
    assert found == [], "autopilot/core breaks its rules:\n" + "\n".join(found)


def test_the_core_checker_finds_planted_impurities(tmp_path):
    core = tmp_path / "autopilot" / "core"
    core.mkdir(parents=True)
    (core / "clean.py").write_text(
        '"""Doc."""\nfrom math import pi\nimport numpy as np\nNAMES: tuple[str, ...] = ("a", "b")\n'
        "X, Y = range(2)\nState = tuple[float, ...]\nTWO_PI = 2 * pi\nLIMIT = -1.5\n__all__ = ['f']\n"
        "def f(x):\n    cache = {}\n    return np.sum(x)\n")
    (core / "dirty.py").write_text(
        "import yaml\nfrom pathlib import Path\n_CACHE: dict[int, str] = {}\nWEIGHTS = dict(a=1)\n"
        "ITEMS = [1, 2]\n_CACHE.update(a=1)\n"
        "def load(p):\n    import json\n    global ITEMS\n    np.savetxt(p, ITEMS)\n    return open(p).read()\n")
    assert core_impurities(tmp_path) == [
        "autopilot/core/dirty.py:1: imports yaml",
        "autopilot/core/dirty.py:2: imports pathlib",
        "autopilot/core/dirty.py:8: imports json",
        "autopilot/core/dirty.py:9: global ITEMS",
        "autopilot/core/dirty.py:10: calls np.savetxt()",
        "autopilot/core/dirty.py:11: calls open()",
        "autopilot/core/dirty.py:3: module-level mutable state: _CACHE = {}",
        "autopilot/core/dirty.py:4: module-level mutable state: WEIGHTS = dict(a=1)",
        "autopilot/core/dirty.py:5: module-level mutable state: ITEMS = [1, 2]",
        "autopilot/core/dirty.py:6: runs code at module level: _CACHE.update(a=1)",
    ]
