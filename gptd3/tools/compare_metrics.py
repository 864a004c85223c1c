"""Compare the metrics of two runs: ``python -m gptd3.tools.compare_metrics ROOT_A ROOT_B``.

Reads every JSON under ``<root>/reports/metrics/`` of both runs and prints each key whose value differs
(or that only one run has), as a path such as ``stage1.json:controllers.pid.settling_step``. Timings are
left out: ``timings.json``, every key containing ``seconds``, ``wall`` or ``minutes`` and every rate per
second (``steps_per_s``, ``episodes_per_s_batched``; not ``per_seed``): they differ between any two runs; so
does ``machine``, which says where a stage ran.
Exits 1 when anything else differs, else 0: a refactoring that must not change a number passes when the
metrics of a run before and after it compare equal.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

METRICS = Path("reports") / "metrics"
SKIPPED_FILES = frozenset({"timings.json"})
TIMING_WORDS = ("seconds", "wall", "minutes")
RUN_FACTS = frozenset({"machine"})
"""Keys that describe where a run ran (:func:`gptd3.core.numerics.machine`), not what it computed."""
RATE = re.compile(r"per_s(_|$)")
"""A rate per second (``steps_per_s``, ``eval_episodes_per_s_alone``), which ``per_seed`` is not."""


def _is_timing(key: str) -> bool:
    return key in RUN_FACTS or any(w in key for w in TIMING_WORDS) or RATE.search(key) is not None


def differences(a: Any, b: Any, where: str = "") -> Iterator[str]:
    """The paths (``a.b.0.c``) at which two JSON values differ, timing keys left out."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if _is_timing(str(k)):
                continue
            here = f"{where}.{k}" if where else str(k)
            if k not in a or k not in b:
                yield f"{here} (only in {'the second' if k not in a else 'the first'})"
            else:
                yield from differences(a[k], b[k], here)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            yield f"{where} (lengths {len(a)} and {len(b)})"
        else:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                yield from differences(x, y, f"{where}.{i}" if where else str(i))
    elif a != b or type(a) is not type(b):
        yield f"{where}: {a!r} != {b!r}"


def compare(root_a: Path, root_b: Path) -> list[str]:
    """Every difference between the metrics of two run roots (file-qualified)."""
    files_a = {p.relative_to(root_a / METRICS) for p in (root_a / METRICS).rglob("*.json")}
    files_b = {p.relative_to(root_b / METRICS) for p in (root_b / METRICS).rglob("*.json")}
    out = []
    for rel in sorted(files_a | files_b):
        if rel.name in SKIPPED_FILES:
            continue
        if rel not in files_a or rel not in files_b:
            out.append(f"{rel} (only in {root_a if rel in files_a else root_b})")
            continue
        a = json.loads((root_a / METRICS / rel).read_text())
        b = json.loads((root_b / METRICS / rel).read_text())
        out.extend(f"{rel}:{d}" for d in differences(a, b))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root_a", type=Path)
    parser.add_argument("root_b", type=Path)
    args = parser.parse_args(argv)
    for root in (args.root_a, args.root_b):
        if not (root / METRICS).is_dir():
            print(f"{root}: no {METRICS}/", file=sys.stderr)
            return 2
    diffs = compare(args.root_a, args.root_b)
    for d in diffs:
        print(d)
    n = len(list((args.root_a / METRICS).rglob("*.json")))
    print(f"{len(diffs)} differing keys ({n} metric files in {args.root_a})", file=sys.stderr)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
