"""The package stays readable: short functions, thin stage modules, and a repository that explains itself."""

from __future__ import annotations

import ast

from gptd3.core.codebase import PACKAGE, REPO, import_closure

MAX_FUNCTION_LINES = 80
MAX_STAGE_MODULE_LINES = 200


def test_no_function_is_longer_than_80_lines():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({n} lines)")
    assert long == []


def test_stage_modules_only_orchestrate():
    big = [
        f"{p.name} ({n} lines)"
        for p in sorted((PACKAGE / "stages").glob("*.py"))
        if (n := len(p.read_text().splitlines())) > MAX_STAGE_MODULE_LINES
    ]
    assert big == []
    for p in (PACKAGE / "stages").glob("*.py"):
        imported = {str(f.relative_to(PACKAGE)) for f in import_closure(sources=[p.read_text()])}
        others = {f"stages/{q.name}" for q in (PACKAGE / "stages").glob("*.py")} - {
            f"stages/{p.name}",
            "stages/common.py",
            "stages/__init__.py",
        }
        assert not imported & others, f"{p.name} imports another stage: {sorted(imported & others)}"


def test_the_repository_cites_no_outside_document():
    """Everything a reader needs is in the repository (docs/method.md), not in a brief it does not ship."""
    offenders = []
    for path in [
        *PACKAGE.rglob("*.py"),
        *(REPO / "tests").glob("*.py"),
        *(REPO / "notebooks").glob("*.ipynb"),
        REPO / "README.md",
        REPO / "params.yaml",
        REPO / "dvc.yaml",
        *(REPO / "docs").glob("*.md"),
    ]:
        text = path.read_text()
        if "DESIGN " + "section" in text or "../" + "shared" in text:
            offenders.append(str(path.relative_to(REPO)))
    assert offenders == []
