"""The house rules of ``../shared/DESIGN.md``, read from the code's own imports.

Imports are read statically (every ``import`` in a module, function-level ones
included, except under ``if TYPE_CHECKING:``), so a lazy import does not hide a
circle or a layer crossed the wrong way.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "crowdplan"

#: Modules allowed over the 1,000-line limit, with the reason; the list only shrinks.
LONG_MODULES: dict[str, str] = {}

#: Layers that must not be imported by a package (DESIGN.md, "Imports run one way").
FORBIDDEN = {
    "crowdplan.core": ("crowdplan.",),  # core imports only itself
    "crowdplan.maps": (
        "crowdplan.costmaps",
        "crowdplan.planners",
        "crowdplan.tracking",
        "crowdplan.navigation",
        "crowdplan.sim",
        "crowdplan.bench",
        "crowdplan.cli",
    ),
    "crowdplan.robots": ("crowdplan.",),
    "crowdplan.humans": (
        "crowdplan.costmaps",
        "crowdplan.planners",
        "crowdplan.tracking",
        "crowdplan.navigation",
        "crowdplan.sim",
        "crowdplan.bench",
        "crowdplan.cli",
    ),
    "crowdplan.costmaps": (
        "crowdplan.planners",
        "crowdplan.tracking",
        "crowdplan.navigation",
        "crowdplan.sim",
        "crowdplan.bench",
        "crowdplan.cli",
    ),
    "crowdplan.tracking": (
        "crowdplan.planners",
        "crowdplan.navigation",
        "crowdplan.sim",
        "crowdplan.bench",
        "crowdplan.cli",
    ),
    "crowdplan.planners": (
        "crowdplan.navigation",
        "crowdplan.tracking",
        "crowdplan.sim",
        "crowdplan.bench",
        "crowdplan.cli",
    ),
    "crowdplan.navigation": ("crowdplan.sim", "crowdplan.bench", "crowdplan.cli"),
    "crowdplan.sim": ("crowdplan.bench", "crowdplan.cli"),
    "crowdplan.bench": ("crowdplan.cli",),
}
ALLOWED_INSIDE = {"crowdplan.core": ("crowdplan.core",), "crowdplan.robots": ("crowdplan.core",)}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hidden = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for n in ast.walk(node)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _cycles() -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return out


def test_the_reader_sees_the_imports_it_should():
    """The static reader is the oracle of the rules below: check it on known edges."""
    assert "crowdplan.core.registry" in GRAPH["crowdplan.core.plugins"]
    assert "crowdplan.planners.base" in GRAPH["crowdplan.planners.astar"]
    assert "crowdplan.maps.collision" in GRAPH["crowdplan.planners.astar"]


def test_no_import_circle():
    assert _cycles() == []


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_imports_run_one_way(layer):
    crossings = []
    for name, deps in GRAPH.items():
        if name != layer and not name.startswith(layer + "."):
            continue
        allowed = ALLOWED_INSIDE.get(layer, (layer,))
        for dep in deps:
            if dep.startswith(allowed) or dep == layer or dep.startswith(layer + "."):
                continue
            if dep.startswith(FORBIDDEN[layer]):
                crossings.append(f"{name} -> {dep}")
    assert crossings == []


def test_planners_reach_people_only_through_costmaps():
    reaching = {
        name
        for name, deps in GRAPH.items()
        if name.startswith("crowdplan.planners")
        and any(d.startswith("crowdplan.humans") for d in deps)
    }
    assert reaching == set()


def test_no_module_over_a_thousand_lines():
    long = {
        name: n
        for name, path in MODULES.items()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > 1000
    }
    assert set(long) <= set(LONG_MODULES), {m: long[m] for m in set(long) - set(LONG_MODULES)}


def _weight_names(tree: ast.AST) -> set[str]:
    """Names ending in ``_weight`` that a user sets: fields, parameters, keywords, options."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, ast.keyword) and node.arg:
            names.add(node.arg)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if node.value.startswith("--"):
                names.add(node.value[2:].replace("-", "_"))
    return {n for n in names if n.endswith("_weight")}


def test_every_weight_has_its_one_name():
    from crowdplan.core.weights import WEIGHTS

    used = {
        name: sorted(_weight_names(ast.parse(path.read_text(encoding="utf-8"))))
        for name, path in MODULES.items()
    }
    unknown = {m: [n for n in ns if n not in WEIGHTS] for m, ns in used.items()}
    assert {m: ns for m, ns in unknown.items() if ns} == {}
    # ... and every name in the table is used somewhere.
    assert set(WEIGHTS) == {n for ns in used.values() for n in ns}
