"""The package's layers: no module imports one above it (so there is no import cycle across
layers), and every module opens with a docstring saying its job."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ahmp_ompl"

#: Layers, bottom first; a module may import its own layer and the ones below. A package is one
#: layer (its modules may import each other).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "results", "jsonutil"),
    ("world",),
    ("ompl_state",),
    ("resources",),
    ("octomap",),
    ("robot", "scene"),
    ("srdf", "dofcost", "joint_limits", "reach"),
    ("collision",),
    ("space", "ik", "wholebody_ik", "shortening"),
    ("ompl_planners",),
    ("roadmap",),
    ("hms", "belief", "evidence"),
    ("store",),
    ("trajectory",),
    ("sim",),
    ("ahmp", "planner"),
    ("bench",),
    ("viewer",),
    ("cli",),
    ("__init__",),
)
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}

#: The ``store`` package's own modules, bottom first (one module each: none imports one above it,
#: so the parts of ``ExperienceStore`` never import each other or the class made of them).
STORE_LAYERS: tuple[tuple[str, ...], ...] = (
    ("schema",),
    ("fingerprint",),
    ("encoding",),
    ("sqlfile",),
    ("connection",),
    ("roadmap_blobs", "hms_records", "records"),
    ("experience",),
    ("__init__",),
)
STORE_RANK = {name: i for i, layer in enumerate(STORE_LAYERS) for name in layer}


def _unit(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imported_units(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    depth = len(path.relative_to(PACKAGE).parts)  # 1 for top-level modules, 2 inside a package
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            if node.level == depth:  # relative to the package root
                if node.module:
                    out.add(node.module.split(".")[0])
                else:
                    out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ahmp_ompl."):
            out.add(node.module.split(".")[1])
    return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "_data" not in p.parts)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_layer_above_it(path: Path) -> None:
    """Each module imports only its own layer and the layers below (the list above)."""
    unit = _unit(path)
    assert unit in RANK, f"{unit} has no layer in tests/test_layers.py; add it"
    above = sorted(u for u in _imported_units(path) if u in RANK and RANK[u] > RANK[unit])
    assert not above, f"{path.relative_to(PACKAGE)} imports {above}, above its layer"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_says_its_job(path: Path) -> None:
    """Each module opens with a docstring."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    assert doc and len(doc.split()) >= 3, f"{path.relative_to(PACKAGE)} has no module docstring"


@pytest.mark.parametrize("path", sorted((PACKAGE / "store").glob("*.py")), ids=lambda p: p.stem)
def test_store_modules_import_only_those_below(path: Path) -> None:
    """Inside the store package a module imports only the modules of its layer or below, and
    the parts of the store (roadmap, HMS, records) not each other."""
    unit = path.stem
    assert unit in STORE_RANK, f"store/{path.name} has no layer in STORE_LAYERS; add it"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported = {node.module.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module}
    bad = sorted(u for u in imported if u != unit and STORE_RANK.get(u, -1) >= STORE_RANK[unit])
    assert not bad, f"store/{path.name} imports {bad}, not below it"


def _runtime_package_imports(package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports at run time (deferred imports
    included, ``if TYPE_CHECKING:`` blocks not)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((PACKAGE / package).glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skip.update(id(n) for b in node.body for n in ast.walk(b))
        out: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in skip or not isinstance(node, ast.ImportFrom) or node.level != 1:
                continue
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out.update(a.name for a in node.names)
        graph[path.stem] = out - {path.stem}
    return graph


@pytest.mark.parametrize("package", ["collision", "roadmap", "ahmp", "store"])
def test_no_import_cycle_inside_a_package(package: str) -> None:
    """No module of a package imports, directly or through others, a module that imports it
    (a deferred import does not hide a cycle)."""
    graph = _runtime_package_imports(package)
    graph.pop("__init__", None)
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph:
                continue
            assert state.get(nxt) != 1, f"import cycle in {package}/: {' -> '.join([*trail, node, nxt])}"
            if nxt not in state:
                visit(nxt, [*trail, node])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])


def test_collision_and_roadmap_packages_import_light() -> None:
    """``import ahmp_ompl.collision`` loads neither numba nor coal, and ``ahmp_ompl.roadmap``
    not numba (the kernels load with the first check or search)."""
    import subprocess
    import sys

    code = ("import sys, ahmp_ompl.collision as c; a = sorted(m for m in ('numba', 'coal') if m in sys.modules); "
            "import ahmp_ompl.roadmap; print(a, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=PACKAGE.parent, timeout=120).stdout.split()
    assert out == ["[]", "False"], out


@pytest.mark.parametrize("path", [p for p in MODULES if p.name != "__init__.py"],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_is_named_in_the_architecture_doc(path: Path) -> None:
    """docs/architecture.md names every module (its file name without ``.py``)."""
    import re

    doc = (PACKAGE.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert re.search(rf"(?<![\w]){re.escape(path.stem)}(?![\w])", doc), \
        f"docs/architecture.md does not name {path.relative_to(PACKAGE)}"
