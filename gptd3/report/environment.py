"""The templates' one Jinja environment and the number formats they share.

The documents are Jinja2 templates in :data:`TEMPLATES`; every sentence and table is written there, and every
number, ratio and comparison they show is computed in Python into their context (a test parses the templates
and finds no arithmetic and no filter that computes). What the templates may do with a value is format it:
the filters here, and Jinja's own for joining and listing. The environment is built once, by
:func:`build_environment`, with every filter it has; no module adds to it afterwards, so what a template can
call is read in one place.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jinja2

TEMPLATES = Path(__file__).resolve().parents[2] / "reports" / "templates"
"""The templates, beside what they render, in the checkout this module comes from (not the working directory's):
``report.md.j2`` (REPORT.md) includes ``results.md.j2`` (the README's results) and ``state_gp.md.j2``;
``claims.md.j2`` words the claims and holds the macros the documents share, ``findings.md.j2`` the findings.
They are deps of the report stage in dvc.yaml (a test checks it)."""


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
    """A fraction as a whole percentage: ``0.57`` -> ``57%``."""
    return f"{x:.0%}"


def ratio(x: float | None) -> str:
    """A ratio to a reference, ``1.24x`` (``never`` where there is none)."""
    return "never" if x is None else f"{x:.2f}x"


def point(xy: Sequence[float]) -> str:
    """A start's position (its first two coordinates) as the report names it: ``(0, 0)``, ``(2.2, 0.1)``."""
    return f"({xy[0]:g}, {xy[1]:g})"


FILTERS = {"num": format, "fmt": fmt, "steps": steps, "lower": lower, "pct": pct, "ratio": ratio, "point": point}
"""The templates' own filters, all of them formats: ``x|num(spec)`` is ``f"{x:spec}"``, the others the functions
above (``cfg.scenario.starts.origin|point`` names a test start)."""


def build_environment() -> jinja2.Environment:
    """The templates' environment with every filter they use (:data:`FILTERS`, beside Jinja's own). A name the
    context lacks raises rather than printing a blank, and a block tag alone on its line leaves no line behind."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,  # the output is Markdown
    )
    env.filters.update(FILTERS)
    return env


ENVIRONMENT = build_environment()
"""The one environment every document and macro is rendered in."""


def render(template: str, context: dict) -> str:
    """``template`` (a file name in :data:`TEMPLATES`) rendered with ``context``."""
    return ENVIRONMENT.get_template(template).render(context)


@functools.cache
def macros(template: str) -> Any:
    """The macros of ``template`` (``claims.md.j2``, ``findings.md.j2``), to call from Python by name."""
    return ENVIRONMENT.get_template(template).module
