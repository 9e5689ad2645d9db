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


def test_the_checker_finds_a_planted_cycle(tmp_path):
    pkg = tmp_path / "autopilot" / "sim"
    pkg.mkdir(parents=True)
    (tmp_path / "autopilot" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text("from . import sil\n")
    (pkg / "sil.py").write_text("def f():\n    from .cli import ProgressBar\n")   # lazy, still a cycle
    (pkg / "plots.py").write_text("from autopilot.sim.sil import f\n")
    assert cycles(import_graph(tmp_path, ("autopilot",))) == [["autopilot.sim.cli", "autopilot.sim.sil"]]
