"""Loading ``params.yaml``: profiles merged over the defaults, validation into :class:`~gptd3.core.config.Config`
with one-line errors, overrides, the settings in a training job's fingerprint, and the resolved file.
"""

from __future__ import annotations

import copy
import os
import sys
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from gptd3.core.config.base import ConfigError, _message
from gptd3.core.config.config import SECTIONS, Config
from gptd3.core.io import write_json


def resolve_profile(profile: str) -> str:
    """``auto`` -> ``smoke`` when the ``CI`` environment variable is set, else ``default``."""
    if profile == "auto":
        return "smoke" if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no") else "default"
    return profile


def read_params(path: str | os.PathLike) -> dict[str, Any]:
    """The raw mapping of a params file (profiles included), with one-line errors for a missing or bad file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: file not found (expected the pipeline's params.yaml)")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" near line {line + 1}" if line is not None else ""
        raise ConfigError(f"{path.name}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path.name}: expected a mapping of sections at the top level")
    return raw


def profiles_of(path: str | os.PathLike) -> list[str]:
    """``default`` and every profile a params file defines."""
    profiles = read_params(path).get("profiles") or {}
    return ["default", *profiles] if isinstance(profiles, dict) else ["default"]


def load_config(path: str | os.PathLike = "params.yaml", profile: str = "default") -> Config:
    """Load, merge the profile overrides into, and validate ``params.yaml``.

    Args:
        path: The YAML file.
        profile: ``default``, a name under ``profiles:``, or ``auto`` (see :func:`resolve_profile`).

    Returns:
        The frozen :class:`Config`.

    Raises:
        ConfigError: one line naming the file, the key and what was expected.
    """
    fname = Path(path).name
    raw = copy.deepcopy(read_params(path))
    profiles = raw.pop("profiles", {}) or {}
    if not isinstance(profiles, dict):
        raise ConfigError(f"{fname}: profiles: expected a mapping of profile name -> overrides")
    profile = resolve_profile(profile)
    if profile != "default":
        if profile not in profiles:
            raise ConfigError(
                f"{fname}: profiles.{profile}: unknown profile (expected one of: {', '.join(['default', *profiles])})"
            )
        raw = _merge(raw, profiles[profile], f"profiles.{profile}", fname)
    return parse_config(raw, fname, profile)


def parse_config(raw: dict[str, Any], fname: str = "params.yaml", profile: str = "default") -> Config:
    """Validate an already-merged mapping into a :class:`Config` (see :func:`load_config`)."""
    unknown = sorted(set(raw) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{fname}: {unknown[0]}: unknown section (expected one of: {', '.join(SECTIONS)}, profiles)")
    missing = [s for s in SECTIONS if s not in raw]
    if missing:
        raise ConfigError(f"{fname}: {missing[0]}: missing section")
    try:
        return Config.model_validate({**raw, "profile": profile, "source": fname})
    except ValidationError as exc:
        raise ConfigError(f"{fname}: {_message(exc.errors()[0])}") from None


def with_overrides(cfg: Config, overrides: dict[str, Any]) -> Config:
    """A copy of ``cfg`` with dotted keys replaced (``{"stage1.reward.k_e": 4.0}``), validated again."""
    raw = cfg.to_dict()
    for dotted, value in overrides.items():
        node = raw
        *parents, last = dotted.split(".")
        for part in parents:
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{cfg.source}: {dotted}: unknown key")
            node = node[part]
        if not isinstance(node, dict) or last not in node:
            raise ConfigError(f"{cfg.source}: {dotted}: unknown key")
        node[last] = value
    return parse_config(raw, cfg.source, cfg.profile)


def training_settings(cfg: Config, sections: tuple[str, ...]) -> dict[str, Any]:
    """The values of ``sections`` that decide what a training job produces (:func:`training_values`)."""
    return {name: training_values(getattr(cfg, name)) for name in sections}


def training_values(value: Any) -> Any:
    """A config value as plain data without its :func:`EvalOnly` fields (they only select or evaluate jobs,
    so they stay out of a job's fingerprint): a section field by field, lists, tuples and mappings item by
    item."""
    if isinstance(value, BaseModel):
        fields = type(value).model_fields.items()
        return {
            n: training_values(getattr(value, n))
            for n, f in fields
            if (f.json_schema_extra or {}).get("training") is not False
        }
    if isinstance(value, (list, tuple)):
        return [training_values(v) for v in value]
    if isinstance(value, dict):
        return {str(k): training_values(v) for k, v in value.items()}
    return value


def save_resolved(cfg: Config, path: str | os.PathLike) -> None:
    """Write the resolved configuration as JSON beside a stage's outputs (atomically)."""
    write_json(path, {"profile": cfg.profile, **cfg.to_dict()})


def _merge(base: Any, over: Any, where: str, fname: str) -> Any:
    if isinstance(over, dict):
        if not isinstance(base, dict):
            raise ConfigError(f"{fname}: {where}: overrides a value that is not a mapping")
        out = dict(base)
        for k, v in over.items():
            if k not in base:
                raise ConfigError(f"{fname}: {where}.{k}: unknown key (a profile may only override existing keys)")
            if v is None:
                del out[k]  # dropped (a required key then fails validation as missing)
            else:
                out[k] = _merge(base[k], v, f"{where}.{k}", fname)
        return out
    return over


def main(argv: list[str] | None = None) -> int:
    """Validate a params file in every profile; print the first error as one line."""
    path = (argv if argv is not None else sys.argv[1:] or ["params.yaml"])[0]
    try:
        for profile in profiles_of(path):
            load_config(path, profile)
    except ConfigError as exc:
        print(f"ConfigError: {exc}", file=sys.stderr)
        return 2
    print(f"{path}: valid ({', '.join(profiles_of(path))})")
    return 0
