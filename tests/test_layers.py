"""The package's import structure: layers that import only below themselves, no import circle, and no import
inside a function without a comment saying why.

A job's training fingerprint hashes the code of the import closure of the modules it runs
(:func:`gptd3.core.codebase.source_digest`, which follows imports at module level and inside functions alike),
so an upward import, even one inside a function, puts a higher module's code into every lower
module's closure: editing a planner or registering a baseline would then move every TD3 fingerprint
(tests/test_fingerprints.py).
The scan below reads the source with ``ast`` (it imports nothing) and counts every import statement,
wherever it sits (inside functions and under ``TYPE_CHECKING`` too), as :mod:`gptd3.core.codebase` does.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from gptd3 import LAYERS

PACKAGE = Path(__file__).resolve().parents[1] / "gptd3"

TOP = len(LAYERS)
"""The layer of the modules directly in ``gptd3/`` (the entry points): above every subpackage."""
LAYER_OF = {pkg: i for i, group in enumerate(LAYERS) for pkg in group}
"""Subpackage (a folder of gptd3/) -> its layer, read from :data:`gptd3.LAYERS`."""

REASON = re.compile(r"#.*\b(lazy|optional)\b", re.IGNORECASE)
"""What a comment on an import inside a function must say (on its line or the line above)."""


def modules() -> dict[str, Path]:
    """Every package module by dotted name (a package by its ``__init__``)."""
    out = {}
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = f.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


MODULES = modules()


def _resolve(name: str) -> str | None:
    """The package module ``name`` names (a submodule, else the nearest module above it)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, tree: ast.AST):
    """``(node, imported package module)`` for every import in ``tree``, relative ones resolved."""
    is_pkg = MODULES[module].name == "__init__.py"
    package = module if is_pkg else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            # `from gptd3 import gp` imports the submodule gptd3.models.gp; `from gptd3.models.gp import X` the module
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for name in names:
            target = _resolve(name) if name.split(".")[0] == "gptd3" else None
            if target is not None and target != module:
                yield node, target


def import_graph() -> dict[str, dict[str, int]]:
    """``{module: {imported module: line}}`` over every import statement of the package."""
    graph: dict[str, dict[str, int]] = {}
    for m, f in MODULES.items():
        edges = graph.setdefault(m, {})
        for node, target in _imports(m, ast.parse(f.read_text(), str(f))):
            edges.setdefault(target, node.lineno)
    return graph


def layer(module: str) -> int:
    """A module's layer: its folder's (the first folder below ``gptd3/``), or :data:`TOP` for a module
    directly in ``gptd3/``. KeyError for a folder that :data:`gptd3.LAYERS` does not list."""
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and MODULES[module].parent == PACKAGE):
        return TOP
    return LAYER_OF[parts[1]]


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One import circle as ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for t in sorted(graph.get(m, {})):
            if state.get(t) == 1:
                return path[path.index(t) :] + [t]
            if t not in state and (c := visit(t)) is not None:
                return c
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)) is not None:
            return c
    return None


def test_the_scan_sees_the_package():
    graph = import_graph()
    assert {"gptd3.agents.trackers", "gptd3.control.laws", "gptd3.envs.tracking", "gptd3.agents.jobs"} <= set(graph)
    assert "gptd3.control.laws" in graph["gptd3.envs.tracking"]
    assert (
        "gptd3.models.gp" in graph["gptd3.agents.trackers"]
    )  # `from gptd3 import gp` counts as an edge to gptd3.models.gp


def test_no_import_circle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b": 1}, "b": {}, "c": {"a": 1}}) is None


def test_every_folder_is_a_layer():
    folders = {d.name for d in PACKAGE.iterdir() if d.is_dir() and (d / "__init__.py").is_file()}
    assert folders == set(LAYER_OF), (
        f"folders not in gptd3.LAYERS: {folders - set(LAYER_OF)}; listed, absent: {set(LAYER_OF) - folders}"
    )


def test_few_modules_sit_directly_in_the_package():
    top = sorted(f.name for f in PACKAGE.glob("*.py"))
    assert len(top) <= 8, top


PER_STAGE = ("stages", "viz/figures")
"""Folders that hold one module per pipeline stage (``adapt.py``, ``state_gp.py``, ...), whose names may
repeat a module's name elsewhere."""


def test_no_two_modules_share_a_name():
    seen: dict[str, list[str]] = {}
    for f in PACKAGE.rglob("*.py"):
        rel = f.relative_to(PACKAGE)
        if f.name != "__init__.py" and str(rel.parent) not in PER_STAGE:
            seen.setdefault(f.name, []).append(str(rel))
    assert not {n: p for n, p in seen.items() if len(p) > 1}


LONG_MODULES: dict[str, str] = {}
"""Modules allowed over :data:`MAX_LINES`, with the reason."""
MAX_LINES = 450


def test_no_module_is_long():
    long = {
        str(f.relative_to(PACKAGE)): n
        for f in PACKAGE.rglob("*.py")
        if (n := len(f.read_text().splitlines())) > MAX_LINES
    }
    assert set(long) <= set(LONG_MODULES), long


def test_imports_go_down_the_layers():
    upward = [
        f"{MODULES[m].relative_to(PACKAGE.parent)}:{line}: {m} (layer {layer(m)}) imports {t} (layer {layer(t)})"
        for m, edges in import_graph().items()
        for t, line in edges.items()
        if layer(t) > layer(m)
    ]
    assert not upward, "upward imports:\n" + "\n".join(upward)


def _function_imports(tree: ast.AST):
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    yield node


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_inside_functions_say_why(module):
    """An import inside a function only keeps a heavy optional dependency out of import time, and a comment
    on its line or the line above says so ("lazy" or "optional")."""
    f = MODULES[module]
    lines = f.read_text().splitlines()
    bare = []
    for node in _function_imports(ast.parse("\n".join(lines), str(f))):
        around = lines[max(node.lineno - 2, 0) : node.end_lineno]
        if not any(REASON.search(line) for line in around):
            bare.append(f"{f.relative_to(PACKAGE.parent)}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    assert not bare, "imports inside functions without a comment saying why (lazy / optional):\n" + "\n".join(bare)


ASSEMBLY = LAYER_OF["agents"]
"""The layer that builds components from the whole configuration (gptd3/agents/parts.py); below it a
component takes the sections it reads."""


def test_below_the_assembly_layer_no_function_takes_the_whole_config():
    """A function below gptd3.agents / gptd3.evaluation takes config sections, never the whole ``Config``
    (a parameter annotated ``Config`` or named ``cfg``), so that what it depends on is in its signature and a
    fingerprint can see it. The config package itself, which defines ``Config``, is exempt."""
    offenders = []
    for m, f in MODULES.items():
        if layer(m) >= ASSEMBLY or m.startswith("gptd3.core.config"):
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs]:
                    ann = ast.unparse(arg.annotation) if arg.annotation is not None else ""
                    if arg.arg == "cfg" or ann.split("|")[0].strip() in ("Config", "config.Config"):
                        offenders.append(f"{f.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}({arg.arg})")
    assert offenders == [], offenders
