"""The pinned numerical code paths (:mod:`gptd3.core.numerics`)."""

from __future__ import annotations

import os
import subprocess
import sys

from gptd3.core.numerics import OPENBLAS_AVX2, OPENBLAS_BASELINE, THREADS, _has_avx2, pin, pins


def test_pin_sets_what_is_unset_and_keeps_explicit_values():
    env = {"MKL_CBWR": "COMPATIBLE", "OPENBLAS_CORETYPE": "Zen"}
    got = pin(env)
    assert set(got) == set(pins()) and got["MKL_CBWR"] == "COMPATIBLE"
    assert all(env[k] == "1" for k in THREADS) and env["ATEN_CPU_CAPABILITY"] == pins()["ATEN_CPU_CAPABILITY"]
    assert env["OPENBLAS_CORETYPE"] == got["OPENBLAS_CORETYPE"] == "Zen"  # set explicitly: kept
    fresh: dict[str, str] = {}
    pin(fresh)
    assert fresh["OPENBLAS_CORETYPE"] == (OPENBLAS_AVX2 if _has_avx2() else OPENBLAS_BASELINE)


def test_the_tests_run_the_pinned_openblas_kernels():
    """conftest.py pinned OpenBLAS's core type before NumPy loaded it: threadpoolctl reports those kernels."""
    from gptd3.core.numerics import openblas_kernels

    assert openblas_kernels().lower() == os.environ["OPENBLAS_CORETYPE"].lower()


def test_the_pin_gives_haswell_kernels_on_any_avx2_cpu():
    """In a fresh process whose environment names no core type (OpenBLAS would pick one by CPU generation,
    ``SkylakeX`` on some AVX-512 CPUs), the pin makes OpenBLAS run its AVX2 kernels, ``Haswell``."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    code = "from gptd3.core.numerics import pin, openblas_kernels; pin(); print(openblas_kernels())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    want = OPENBLAS_AVX2 if _has_avx2() else OPENBLAS_BASELINE
    assert out.stdout.strip().lower() == want.lower()


def test_the_tests_run_on_the_pinned_kernels():
    """conftest.py pinned the paths before torch loaded: torch runs the kernels the variable names."""
    import torch

    assert all(k in os.environ for k in pins())
    assert torch.backends.cpu.get_cpu_capability() == os.environ["ATEN_CPU_CAPABILITY"].upper()


def test_the_tests_run_numpys_avx2_loops():
    """conftest.py pinned NumPy before it loaded: none of its dispatch targets above AVX2 (``X86_V3``) is on,
    and where the CPU has AVX2, the AVX2 target is (the pin takes away no more than AVX-512)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    assert os.environ["NPY_DISABLE_CPU_FEATURES"] == pins()["NPY_DISABLE_CPU_FEATURES"]
    wider = __cpu_dispatch__[__cpu_dispatch__.index("X86_V3") + 1 :]
    assert wider and not [t for t in wider if __cpu_features__.get(t)]
    assert __cpu_features__["X86_V3"] == _has_avx2()


def test_the_machine_record_names_the_cpu_and_the_pinned_paths():
    """Each stage's metrics say where it ran: what the CPU has, and the kernels torch and NumPy ran, which
    the pins make AVX2 ones on any CPU with AVX2, AVX-512 or not."""
    import torch  # noqa: F401 (loaded: the record names its kernels)

    from gptd3.core.numerics import machine

    m = machine()
    assert set(m) == {"cpu", "cores", "avx2", "avx512", "torch_kernels", "numpy_loops", "openblas_kernels"}
    assert m["openblas_kernels"].lower() == os.environ["OPENBLAS_CORETYPE"].lower()
    assert m["cpu"] and m["cores"] >= 1 and m["avx2"] == _has_avx2()
    assert (m["torch_kernels"], m["numpy_loops"]) == (("AVX2", "X86_V3") if m["avx2"] else ("DEFAULT", "baseline"))
