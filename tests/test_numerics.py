"""The pinned numerical code paths (:mod:`gptd3.numerics`)."""

from __future__ import annotations

import os

from gptd3.numerics import THREADS, pin, pins


def test_pin_sets_what_is_unset_and_keeps_explicit_values():
    env = {"MKL_CBWR": "COMPATIBLE", "OPENBLAS_CORETYPE": "Haswell"}
    got = pin(env)
    assert set(got) == set(pins()) and got["MKL_CBWR"] == "COMPATIBLE"
    assert all(env[k] == "1" for k in THREADS) and env["ATEN_CPU_CAPABILITY"] == pins()["ATEN_CPU_CAPABILITY"]
    assert env["OPENBLAS_CORETYPE"] == "Haswell"  # never touched


def test_the_tests_run_on_the_pinned_kernels():
    """conftest.py pinned the paths before torch loaded: torch runs the kernels the variable names."""
    import torch

    assert all(k in os.environ for k in pins())
    assert torch.backends.cpu.get_cpu_capability() == os.environ["ATEN_CPU_CAPABILITY"].upper()
