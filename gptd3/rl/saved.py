"""Saved models: the algorithm class of each learner, what a model file holds, and loading one.

:func:`load_model` loads a stable-baselines3 zip (from either learner) for inference, with one
:class:`~gptd3.core.paths.InputError` line for a file that is not one; :func:`content_digest` hashes the
tensors a model file holds, for the fingerprints of the jobs that build on it.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from gptd3.core.paths import InputError, cause, rebuild_hint
from gptd3.rl import policies  # noqa: F401  (saved TD3_1 models name DualPathTD3Policy: loading imports it)

LEARNERS: dict[str, dict[str, type[BaseAlgorithm]]] = {
    "batched": {"td3": TD3, "ddpg": DDPG},
    "sb3": {"td3": TD3, "ddpg": DDPG},
}
"""The stable-baselines3 class of each ``rl.backend`` and algorithm: SB3's own learns with it (``sb3``); the
seed-batched learner (:mod:`gptd3.rl.batched`) trains its own stacked networks and saves each seed as a model
of this class, so a model of either backend loads, evaluates and fine-tunes alike."""


def content_digest(path: str | Path) -> str:
    """sha256 of the tensors a model file holds (part of the fingerprints of jobs that depend on it).

    File bytes will not do: ``torch.save`` writes a random serialisation id and SB3's zip files carry
    time stamps, so two saves of the same weights differ. Handles GP files (``torch.save`` of tensor
    dicts) and SB3 model zips (their ``policy.pth``).
    """
    path = Path(path)
    if zipfile.is_zipfile(path) and "policy.pth" in zipfile.ZipFile(path).namelist():
        state = torch.load(io.BytesIO(zipfile.ZipFile(path).read("policy.pth")), weights_only=True)
    else:
        state = torch.load(path, weights_only=True)
    h = hashlib.sha256()

    def visit(prefix: str, obj: Any) -> None:
        if isinstance(obj, dict):
            for k in sorted(obj):
                visit(f"{prefix}/{k}", obj[k])
        elif isinstance(obj, torch.Tensor):
            h.update(prefix.encode())
            h.update(obj.detach().cpu().contiguous().numpy().tobytes())
        else:
            h.update(f"{prefix}={obj!r}".encode())

    visit("", state)
    return h.hexdigest()


MODEL_MEMBERS = ("data", "policy.pth")
"""What every stable-baselines3 model zip holds: its settings (JSON) and the policy's weights."""


def load_model(path: str | Path, algo: str = "td3") -> BaseAlgorithm:
    """Load a saved model for inference (no environment needed). A file that is not a whole stable-baselines3
    model zip (truncated, corrupt, another zip, a zip without ``policy.pth``) or that does not load ends in
    one :class:`~gptd3.core.paths.InputError` line naming the file, the fault and the command that rebuilds it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: model not found (run the training stage first)")
    fault = model_zip_fault(path)
    if fault:
        raise InputError(f"{path}: {fault} ({rebuild_hint(path)})")
    try:
        return LEARNERS["sb3"][algo].load(path, device="cpu")
    except Exception as exc:  # an archive of the right shape whose contents SB3 cannot rebuild
        raise InputError(
            f"{path}: not a {algo.upper()} model that loads ({cause(exc)}) ({rebuild_hint(path)})"
        ) from None


def model_zip_fault(path: Path) -> str:
    """What is wrong with a model zip before stable-baselines3 opens it (the archive, its members, the
    settings' JSON), or ``""``."""
    if not zipfile.is_zipfile(path):
        return "not a zip archive (truncated, or not a stable-baselines3 model)"
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            missing = [m for m in MODEL_MEMBERS if m not in names]
            if missing:
                return f"a zip without {missing[0]!r} (truncated, or not a stable-baselines3 model)"
            bad = archive.testzip()
            if bad is not None:
                return f"member {bad!r} is corrupt (its CRC does not match)"
            text = archive.read("data")
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return f"a corrupt zip archive ({cause(exc)})"
    try:
        settings = json.loads(text)
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        return f"its 'data' member is not JSON ({cause(exc)})"
    if not isinstance(settings, dict) or "policy_class" not in settings:
        return "its 'data' member has no 'policy_class' (not a stable-baselines3 model)"
    return ""
