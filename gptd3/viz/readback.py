"""Reading a ``.rrd`` back without a viewer: what it holds, and what is wrong with it.

:func:`check_recording` lists what a reviewer would miss in a file the pipeline wrote (a test runs it on
every recording); :func:`read_back` counts the rows per entity.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from rerun.chunk import RrdReader


@dataclass
class RecordingContents:
    """What a ``.rrd`` holds: temporal rows and static logs per entity, components, and the saved views."""

    rows: dict[str, int] = field(default_factory=dict)
    static_logs: Counter = field(default_factory=Counter)
    components: dict[str, set[str]] = field(default_factory=dict)
    views: list[dict] = field(default_factory=list)


def read_back(path: str | Path) -> dict[str, int]:
    """Rows per entity path in a ``.rrd`` file (temporal chunks only), without a viewer."""
    return inspect_recording(path).rows


def inspect_recording(path: str | Path) -> RecordingContents:
    """Read a recording and its blueprint back without a viewer."""
    reader = RrdReader(str(path))
    out = RecordingContents()
    for chunk in reader.stream():
        ent = str(chunk.entity_path)
        names = set(chunk.to_record_batch().schema.names) - {"rerun.controls.RowId"}
        out.components.setdefault(ent, set()).update(n for n in names if ":" in n)
        if chunk.is_static:
            out.static_logs[ent] += chunk.num_rows  # static logs of one entity may share a chunk
        else:
            out.rows[ent] = out.rows.get(ent, 0) + chunk.num_rows
    views: dict[str, dict] = {}
    for bp in reader.blueprints():
        for chunk in reader.store(store=bp).stream():
            ent = str(chunk.entity_path)
            if not ent.startswith("/view/"):
                continue
            view = views.setdefault(ent.split("/")[2], {})
            batch = chunk.to_record_batch().to_pydict()
            for key in (
                "ViewBlueprint:display_name",
                "ViewBlueprint:class_identifier",
                "ViewBlueprint:space_origin",
                "ViewContents:query",
            ):
                if key in batch and batch[key]:
                    view[key.split(":")[1]] = batch[key][-1]
    out.views = list(views.values())
    return out


def _flat(value) -> list[str]:
    if isinstance(value, str):
        return [value]
    return [s for v in (value or []) for s in _flat(v)]


def _matches(entity: str, pattern: str) -> bool:
    """Rerun's entity-path query: ``a/b`` is that entity, ``a/b/**`` it and everything below it."""
    p = "/" + pattern.strip().lstrip("+").strip().lstrip("/")
    if p.endswith("/**"):
        return entity == p[:-3] or entity.startswith(p[:-3] + "/")
    return entity == p


def check_recording(path: str | Path) -> list[str]:
    """What is wrong with a recording: entities logged statically twice, robots without a body, and views
    (saved in its blueprint) that show nothing but the scale bar. Empty means nothing is."""
    rc = inspect_recording(path)
    problems = [f"{e}: logged statically {n} times" for e, n in rc.static_logs.items() if n > 1]
    for ent in rc.components:
        if ent.endswith("/heading"):
            body = rc.components.get(ent.rsplit("/", 1)[0], set())
            if not any(c.startswith("Cylinders3D:") for c in body):
                problems.append(f"{ent.rsplit('/', 1)[0]}: a robot without a body")
    entities = [e for e in rc.components if e.startswith(("/world", "/metrics")) and e != "/world/scale"]
    if not rc.views:
        problems.append("no views saved in the blueprint")
    for view in rc.views:
        origin = (_flat(view.get("space_origin")) or ["/"])[0].rstrip("/")
        queries = [q for line in _flat(view.get("query")) for q in line.splitlines() if not q.strip().startswith("-")]
        patterns = [q.replace("$origin", origin) for q in queries] or [f"{origin}/**"]
        if not any(_matches(e, p) for e in entities for p in patterns):
            problems.append(f"view {(_flat(view.get('display_name')) or ['?'])[0]!r}: shows nothing")
    return problems
