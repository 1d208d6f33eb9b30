"""The layout rules of the code base, checked on its import graph (read with ast, nothing imported).

Packages depend one way (channel <- anchors <- agents <- coordinator); no package holds more than
a dozen modules directly; no import cycle between modules; no module imports another's private
(_name) definitions; library code never imports the command line; the command line finds the
bench suites through entry points, not by importing benchmarks.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("channel", "anchors", "agents", "coordinator")  # each may import only those before it
PACKAGES = (*LAYERS, "benchmarks")
MAX_MODULES = 12


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _imports(name: str) -> list[tuple[str, str | None]]:
    """(module imported, name taken from it or None) for every import in the module, lazy ones too."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            for a in node.names:
                full = f"{base}.{a.name}"
                found.append((full, None) if full in MODULES else (base, a.name))
    return [(m, n) for m, n in found if m.split(".")[0] in PACKAGES]


GRAPH = {name: _imports(name) for name in MODULES}


def test_no_package_holds_more_than_a_dozen_modules_directly():
    counts: dict[str, int] = defaultdict(int)
    for name, path in MODULES.items():
        if path.name != "__init__.py":
            counts[name.rpartition(".")[0]] += 1
    assert {p: n for p, n in counts.items() if n > MAX_MODULES} == {}


def test_layers_import_only_downwards():
    wrong = []
    for name, imports in GRAPH.items():
        top = name.split(".")[0]
        if top not in LAYERS:
            continue
        allowed = LAYERS[: LAYERS.index(top) + 1]
        wrong += [(name, m) for m, _ in imports if m.split(".")[0] not in allowed]
    assert wrong == []


def test_no_import_cycle_between_modules():
    edges = {name: {m for m, _ in imports if m in MODULES and m != name} for name, imports in GRAPH.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(trail[trail.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for name in sorted(edges):
        if name not in state:
            visit(name, [name])
    assert cycles == []


def test_no_module_imports_a_private_name_of_another():
    private = [(name, f"{m}.{n}") for name, imports in GRAPH.items() for m, n in imports
               if n and n.startswith("_") and not n.startswith("__") and m != name]
    assert private == []


def test_library_code_never_imports_the_command_line():
    cli = "coordinator.cli"
    wrong = [(name, m) for name, imports in GRAPH.items() for m, _ in imports
             if (m == cli or m.startswith(cli + ".")) and not (name == cli or name.startswith(cli + "."))
             and name.split(".")[0] in LAYERS]
    assert wrong == []


def test_coordinator_does_not_import_benchmarks():
    wrong = [(name, m) for name, imports in GRAPH.items() if name.startswith("coordinator")
             for m, _ in imports if m.split(".")[0] == "benchmarks"]
    assert wrong == []


def test_tests_do_not_import_private_names():
    private = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in PACKAGES:
                private += [f"{path.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.startswith("__")]
    assert private == []
