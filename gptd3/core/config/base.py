"""The field types every section is built from, the :class:`Section` base, and the wording of errors.

Each type is a pydantic constraint that carries the whole expectation for its error message (``expected an
integer > 0``); :func:`_keyed` and :func:`_cross` word the errors of model validators, and :func:`_message`
turns the first pydantic error into the one line of a :class:`ConfigError`.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, WrapValidator, model_validator
from pydantic_core import PydanticCustomError


class ConfigError(ValueError):
    """A one-line, human-readable configuration error (file, key, expectation)."""


# --------------------------------------------------------------------------------------------------
# Types: pydantic constraints, each with the whole expectation for its error message
# --------------------------------------------------------------------------------------------------


def _expect(what: str, items: bool = False) -> WrapValidator:
    """Word any error of the value as ``expected WHAT`` (``items``: errors inside the value pass through)."""

    def wrap(value: Any, handler: Any) -> Any:
        try:
            return handler(value)
        except ValidationError as exc:
            errors = exc.errors()
            if items and all(e["loc"] and e["type"] != "missing" for e in errors):
                raise
            finite = any(e["type"] == "finite_number" for e in errors)
            raise PydanticCustomError(
                "expected", "expected {what}", {"what": "a finite number" if finite else what}
            ) from None

    return WrapValidator(wrap)


def _bounded(what: str, bounds: dict[str, float]) -> str:
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    return " ".join([what, " and ".join(f"{words[k]} {v:g}" for k, v in bounds.items())]).strip()


def Num(**bounds: float) -> Any:  # noqa: N802 (a type, spelt like one)
    """A finite float (ints accepted, bools and strings not) within ``gt/ge/lt/le`` bounds."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, **bounds), _expect(_bounded("a number", bounds))]


def Int(**bounds: float) -> Any:  # noqa: N802
    """An int (bools and floats not accepted) within ``gt/ge/lt/le`` bounds."""
    return Annotated[int, Field(strict=True, **bounds), _expect(_bounded("an integer", bounds))]


def Fixed(item: Any, n: int = 2) -> Any:  # noqa: N802
    """A list of exactly ``n`` items (a tuple)."""
    return Annotated[tuple[(item,) * n], _expect(f"a list of {n} numbers", items=True)]


def List(item: Any, plural: str, min_length: int = 1) -> Any:  # noqa: N802
    """A list of any length >= ``min_length`` (a tuple)."""
    what = f"a {'non-empty ' if min_length else ''}list of {plural}"
    return Annotated[tuple[item, ...], Field(min_length=min_length), _expect(what, items=True)]


Flag = Annotated[bool, Field(strict=True), _expect("true or false")]
Name = Annotated[str, Field(strict=True, min_length=1), _expect("a non-empty string")]
Workers = Annotated[Literal["auto"] | Annotated[int, Field(strict=True, gt=0)], _expect('"auto" or a whole number > 0')]
"""Parallel processes: ``auto`` (every core this process may use, :func:`gptd3.core.numerics.usable_cores`) or a
number (capped by those cores). Results never depend on it."""
Pair = Fixed(Num())
Pose = Fixed(Num(), 3)
Seeds = List(Int(ge=0), "integers")
Names = List(Name, "names")


def EvalOnly(**kw: Any) -> Any:  # noqa: N802
    """A field that selects or evaluates training jobs but does not change what any one job produces."""
    return Field(json_schema_extra={"training": False}, **kw)


def _keyed(text: str, sep: str = ".") -> PydanticCustomError:
    """An error whose ``text`` starts with a key relative to the model that raises it; the formatter joins
    the model's location and the text with ``sep`` (``": "`` where the whole model is at fault)."""
    return PydanticCustomError("gptd3_keyed", "{text}", {"text": text, "sep": sep})


def _cross(key: str, expected: str, got: Any, sep: str = ".") -> PydanticCustomError:
    """A cross-field error: ``key: expected EXPECTED, got GOT``."""
    return _keyed(f"{key}: expected {expected}, got {_shown(got)}", sep)


def _shown(value: Any) -> str:
    if isinstance(value, (int, float, str, bool, type(None))):
        return json.dumps(value)
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float, str)) for v in value):
        return json.dumps(list(value))
    return type(value).__name__


def _check_ranges(ranges: dict[str, tuple], expected: str, ok: Any) -> None:
    """Raise for the first ``name: (low, high)`` that ``ok(low, high)`` rejects (the model is at fault)."""
    for name, (lo, hi) in ranges.items():
        if not ok(lo, hi):
            raise _cross(name, expected, [lo, hi], sep=": ")


class Section(BaseModel):
    """Base of every section: frozen, no unknown keys, field docstrings as descriptions."""

    model_config = ConfigDict(frozen=True, extra="forbid", use_attribute_docstrings=True)

    @model_validator(mode="before")
    @classmethod
    def _keys(cls, data: Any) -> Any:
        """Unknown and missing keys, with the keys a section takes or the missing field's description."""
        if isinstance(data, dict):
            for key in data:
                if key not in cls.model_fields:
                    raise _keyed(f"{key}: unknown key (expected one of: {', '.join(cls.model_fields)})")
            for key, info in cls.model_fields.items():
                if info.is_required() and key not in data:
                    raise _keyed(f"{key}: missing key ({(info.description or 'required').splitlines()[0]})")
        return data


# --------------------------------------------------------------------------------------------------
# Errors: one pydantic error as one line
# --------------------------------------------------------------------------------------------------


def _message(err: dict) -> str:
    """One pydantic error as ``key: expected ..., got ...``."""
    key = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in err["loc"]).lstrip(".")
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "gptd3_keyed":
        return f"{key}{ctx['sep']}{err['msg']}" if key else err["msg"]
    if kind == "expected":
        what = ctx["what"]
    elif kind == "literal_error":
        what = "one of " + ctx["expected"].replace("'", "").replace(" or ", ", ")
    elif kind in ("model_type", "dict_type", "model_attributes_type"):
        what = "a mapping"
    elif kind == "too_short":
        what = "a non-empty mapping" if ctx["min_length"] == 1 else f"a mapping of {ctx['min_length']} or more entries"
    else:
        return f"{key}: {err['msg']}, got {_shown(err['input'])}"
    return f"{key}: expected {what}, got {_shown(err['input'])}"
