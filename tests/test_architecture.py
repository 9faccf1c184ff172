"""The layering DESIGN.md promises, checked on the source: no file-level import cycles, one-way dependencies, and
no way to a driver around the safety supervisor (tests included)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("stack", "drivers", "calibration", "sim", "policies", "safety", "logs")


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        for name in names:
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name:
                out.add(name)
    return out


def _graph():
    modules = _modules()
    return {name: _imports(path, modules) - {name} for name, path in modules.items()}


def test_no_import_cycles_between_files():
    graph = _graph()
    # A module importing its own package's __init__ is how Python packages work, not a cycle between files.
    edges = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph.items()}
    done: set[str] = set()
    cycles = []

    def visit(node, path):
        for nxt in edges[node]:
            if nxt in path:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in done:
                visit(nxt, path + [nxt])
        done.add(node)

    for module in sorted(edges):
        if module not in done:
            visit(module, [module])
    assert cycles == []


def _package_imports(package: str) -> set[str]:
    graph = _graph()
    return {dep.split(".")[0] for name, deps in graph.items() if name.split(".")[0] == package for dep in deps}


def test_policies_are_hardware_agnostic():
    assert _package_imports("policies") & {"drivers", "sim", "safety", "logs", "stack"} == set()


def test_drivers_never_depend_on_the_twin_or_the_loop():
    assert _package_imports("drivers") & {"sim", "policies", "logs"} == set()
    deep = {d for name, deps in _graph().items() if name.startswith("drivers") for d in deps}
    assert {d for d in deep if d.startswith("stack")} <= {"stack.errors", "stack.description", "stack.settings",
                                                          "stack.description.facts"}


def test_safety_never_depends_on_a_particular_driver():
    deep = {d for name, deps in _graph().items() if name.startswith("safety") for d in deps}
    assert {d for d in deep if d.startswith("drivers")} <= {"drivers.base"}
    assert not {d for d in deep if d.startswith(("sim", "policies"))}


def test_only_the_supervisor_can_seal_targets():
    offenders = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[0] in (".venv", "build") or rel.parts[0] == "safety" or path == Path(__file__).resolve():
            continue
        text = path.read_text()
        if "seal_target" in text or "_SEAL" in text:
            offenders.append(str(rel))
    assert offenders == []
