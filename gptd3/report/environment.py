"""The templates' environment and the number formats they share.

The documents are Jinja2 templates in :data:`TEMPLATES`; :mod:`gptd3.report.claims` words the claims with
them, :mod:`gptd3.report.findings` the findings and :mod:`gptd3.report.render` the documents.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import jinja2

from gptd3.report.runs import Run


def fmt(x: Any, nd: int = 0) -> str:
    """A number as the report prints it (``never`` for a missing settling step)."""
    if x is None:
        return "never"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.{nd}f}" if isinstance(x, (int, float)) else str(x)


def steps(x: Any) -> str:
    """A settling step with its unit, or ``never``."""
    return "never" if x is None else f"{x:.0f} steps"


def lower(pct: float) -> str:
    """A reduction in percent as words: ``8.1 % lower`` or ``2.0 % higher``."""
    return f"{abs(pct):.1f} % {'lower' if pct >= 0 else 'higher'}"


def pct(x: float) -> str:
    return f"{x:.0%}"


def start_label(run: Run, start: str) -> str:
    """A test start in words, from ``scenario.starts``: ``(0, 0)``, ``(2.2, 0.1)``."""
    x, y = run.cfg.scenario.starts[start][:2]
    return f"({x:g}, {y:g})"


def path_speed(path: Any) -> float:
    """A leader path's speed (m/s): a circle's circumference over its period, else its ``speed_m_s``."""
    return 2 * math.pi * path.radius_m / path.period_s if path.kind == "circle" else path.speed_m_s


TEMPLATES = Path(__file__).resolve().parents[2] / "reports" / "templates"
"""The templates, beside what they render, in the checkout this module comes from (not the working directory's):
``report.md.j2`` (REPORT.md) includes ``results.md.j2`` (the README's results); ``claims.md.j2`` words the claims.
They are deps of the report stage in dvc.yaml (a test checks it)."""

ENVIRONMENT = jinja2.Environment(
    loader=jinja2.FileSystemLoader(TEMPLATES),
    undefined=jinja2.StrictUndefined,  # a name the context lacks raises, it does not print a blank
    keep_trailing_newline=True,
    trim_blocks=True,  # a block tag alone on its line leaves no line behind
    lstrip_blocks=True,
    autoescape=False,  # the output is Markdown
)
"""The templates' environment. ``x|num(spec)`` is ``f"{x:spec}"``; ``fmt``, ``steps``, ``lower``, ``pct``,
``ratio`` and ``speed`` (:func:`path_speed`) format as the functions here; ``run|start_label(start)`` names a
test start."""
ENVIRONMENT.filters.update(num=format, fmt=fmt, steps=steps, lower=lower, pct=pct, speed=path_speed)
ENVIRONMENT.filters.update(start_label=start_label, ratio=lambda x: "never" if x is None else f"{x:.2f}x")


def render(template: str, context: dict) -> str:
    """``template`` (a file name in :data:`TEMPLATES`) rendered with ``context``."""
    return ENVIRONMENT.get_template(template).render(context)
