"""Which package code a piece of the pipeline runs: the one source of checkpoint code digests and of the
code dependencies of every ``dvc.yaml`` stage.

:func:`import_closure` follows ``gptd3`` imports (module level or inside functions) through the source,
without importing anything. A training job's fingerprint hashes the code of the closure of the modules it
runs (:func:`source_digest`: syntax trees without docstrings and comments, blind to where a module sits);
``make dvc-deps`` (``python -m gptd3.core.codebase``) rewrites the ``gptd3/...`` entries of each stage's
``deps`` in ``dvc.yaml`` to the closure of what its notebook and the stage runner import, and a test fails
when the committed file differs. DVC hashes those files' bytes, so a docstring edit still reruns a stage;
its training jobs then find their finished checkpoints under unchanged fingerprints and are not retrained.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import sys
from collections.abc import Iterable
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
REPO = PACKAGE.parent
RUNNER = "gptd3.run"
"""The module every ``dvc.yaml`` stage command runs (``python -m gptd3.run <stage>``)."""


def module_file(module: str) -> Path | None:
    """``gptd3.a.b`` -> its source file (a module or a package ``__init__``), or None."""
    parts = module.split(".")
    if parts[0] != "gptd3":
        return None
    base = REPO.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


@functools.lru_cache(maxsize=1024)
def _imported_modules(source: str) -> frozenset[str]:
    mods: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mods.add(node.module)
            mods.update(f"{node.module}.{a.name}" for a in node.names)  # `from gptd3 import gp`
    return frozenset(m for m in mods if m.split(".")[0] == "gptd3")


def _files_of(module: str) -> set[Path]:
    """The module's file and every package ``__init__`` that importing it runs."""
    parts = module.split(".")
    out = {f for i in range(1, len(parts) + 1) if (f := module_file(".".join(parts[:i]))) is not None}
    return out


def import_closure(modules: Iterable[str] = (), sources: Iterable[str] = ()) -> list[Path]:
    """Every package file that importing ``modules`` (dotted names) or running ``sources`` (code text)
    can execute, sorted."""
    todo: set[Path] = set()
    for m in modules:
        todo |= _files_of(m)
    for src in sources:
        for m in _imported_modules(src):
            todo |= _files_of(m)
    seen: set[Path] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for m in _imported_modules(f.read_text()):
            todo |= _files_of(m) - seen
    return sorted(seen)


def _is_text(node: ast.AST) -> bool:
    return isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)


class _Canonical(ast.NodeTransformer):
    """The code without what does not change what it computes: docstrings and other bare strings (attribute
    docs), and the package paths of ``gptd3`` imports (``from gptd3.robot import physics`` reads as
    ``from gptd3 import physics``), so that moving a module to another folder changes no digest. Comments
    are not in the tree at all."""

    def generic_visit(self, node: ast.AST) -> ast.AST:
        super().generic_visit(node)
        for name in ("body", "orelse", "finalbody"):
            body = getattr(node, name, None)
            if isinstance(body, list) and body and all(isinstance(b, ast.stmt) for b in body):
                kept = [b for b in body if not _is_text(b)]
                setattr(node, name, kept or ([ast.Pass()] if name == "body" else []))
        return node

    def visit_ImportFrom(self, node: ast.ImportFrom) -> ast.AST:
        if node.level == 0 and node.module and node.module.split(".")[0] == "gptd3":
            node.module = "gptd3"
        return node

    def visit_Import(self, node: ast.Import) -> ast.AST:
        for alias in node.names:
            if alias.name.split(".")[0] == "gptd3":
                alias.name = "gptd3." + alias.name.rpartition(".")[2]
        return node


@functools.lru_cache(maxsize=1024)
def code_digest(source: str) -> str:
    """sha256 of a module's code as it runs: its syntax tree without docstrings, comments, line numbers or
    the folders of the package modules it imports (:class:`_Canonical`)."""
    tree = _Canonical().visit(ast.parse(source))
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


def source_digest(modules: Iterable[str]) -> str:
    """sha256 over the code of the import closure of ``modules``: the sorted :func:`code_digest` of each
    file, so that a docstring, a comment or a module's move changes nothing and an edit of the code does."""
    h = hashlib.sha256()
    for digest in sorted(code_digest(f.read_text()) for f in import_closure(modules)):
        h.update(digest.encode())
    return h.hexdigest()


def notebook_code(path: Path) -> str:
    """The code cells of a notebook, joined."""
    cells = json.loads(path.read_text())["cells"]
    return "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")


def stage_code_deps(notebook: Path) -> list[str]:
    """Repo-relative package files a ``dvc.yaml`` stage runs: its notebook's imports and the runner's."""
    files = import_closure([RUNNER], [notebook_code(notebook)])
    return [str(f.relative_to(REPO)) for f in files]


def rewrite_dvc_deps(text: str, repo: Path = REPO) -> str:
    """``dvc.yaml`` text with each stage's ``gptd3/`` deps replaced by :func:`stage_code_deps` of its
    notebook (the first ``notebooks/*.ipynb`` dep). Everything else in the file stays as it is."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        out.append(line)
        i += 1
        if line.strip() != "deps:":
            continue
        indent = line[: len(line) - len(line.lstrip())] + "  "
        block = []
        while i < len(lines) and lines[i].startswith(indent + "- "):
            block.append(lines[i])
            i += 1
        items = [b[len(indent) + 2 :] for b in block]
        notebooks = [d for d in items if d.startswith("notebooks/") and d.endswith(".ipynb")]
        if not notebooks:
            out.extend(block)
            continue
        kept = [d for d in items if not d.startswith("gptd3/")]
        out.extend(f"{indent}- {d}" for d in kept + stage_code_deps(repo / notebooks[0]))
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m gptd3.core.codebase [--check]``: rewrite (or only compare) the code deps of dvc.yaml."""
    argv = sys.argv[1:] if argv is None else argv
    path = REPO / "dvc.yaml"
    old = path.read_text()
    new = rewrite_dvc_deps(old)
    if "--check" in argv:
        if new != old:
            print(
                "dvc.yaml: the code deps differ from the stages' import closures; run `make dvc-deps`", file=sys.stderr
            )
            return 1
        return 0
    if new != old:
        path.write_text(new)
    print("dvc.yaml: code deps " + ("updated" if new != old else "already up to date"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
