"""The numerical code paths a run is pinned to: environment variables read once, when torch (and the MKL
and OpenMP inside it) or NumPy's OpenBLAS load, so they must be set before the first ``import torch``.

The stage runner (:mod:`gptd3.run`) calls :func:`pin` before papermill starts a stage's kernel, which
inherits them, as do the worker processes the training runner spawns from it; ``tests/conftest.py`` calls
it first thing, before anything imports torch. A variable already set in the environment is left as it
is (set one explicitly to choose another path; :func:`pin` returns the values in force).

* ``ATEN_CPU_CAPABILITY``: torch's own vectorised kernels (reductions, elementwise maths). torch picks the
  widest instruction set the CPU has (AVX-512 where there is one), and each gives other last bits;
  pinned to ``avx2`` where the CPU has AVX2, else ``default`` (plain C++; torch does not check that the
  CPU has the set it is told to use).
* ``MKL_CBWR``: MKL's conditional numerical reproducibility (torch's matrix products and factorisations
  are MKL's). ``AVX2`` gives the same bits on every Intel CPU with AVX2; on an AMD CPU MKL runs its
  ``AUTO`` reproducible branch instead (its usual dispatch, with fixed cache sizes, deterministic
  reductions and static scheduling: no more tuning to the CPU's caches or core count), which Intel does
  not promise to be equal across CPU models. ``MKL_CBWR=COMPATIBLE`` (SSE2 code, the same on any x86 CPU,
  slower) is the stricter choice: set it explicitly where ``AVX2`` is not enough. Where the CPU lacks
  AVX2 the pin is ``COMPATIBLE``.
* ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``: one thread, so that no reduction is
  split by the core count of the machine (the pipeline runs processes in parallel instead; training and
  the GP fit also call ``torch.set_num_threads(1)``).

* ``NPY_DISABLE_CPU_FEATURES``: NumPy's own SIMD loops. NumPy picks, per function, the widest of its
  dispatch targets the CPU has; its AVX-512 targets (``X86_V4``, ``AVX512_ICL``, ``AVX512_SPR`` in NumPy
  2.4) run other ``np.sin``, ``np.cos``, ``np.exp`` code than its AVX2 one (``X86_V3``), with other last
  bits. On an AVX-512 machine that alone moved 31 values of the physics data's motor metrics and, through
  the simulated headings, every trained policy. Pinned to the :data:`NUMPY_AVX512` targets off, so that a
  CPU with AVX-512 runs NumPy's AVX2 loops as a CPU without it does (``tests/test_numerics.py`` checks
  that no dispatch target above ``X86_V3`` is on).

* ``OPENBLAS_CORETYPE``: NumPy's OpenBLAS (its matrix products: the closed-form GP predictor, the physics
  and data code) is built with ``DYNAMIC_ARCH`` and picks its kernels per CPU, by CPU generation rather than
  by instruction set: on an AMD EPYC of family 25 it takes ``SkylakeX`` (AVX-512), on one of family 26
  ``Haswell``, and the two give other last bits (the validation scenarios' top speeds moved by up to 1.2e-12,
  and through them every trained policy). Pinned to :data:`OPENBLAS_AVX2` (``Haswell``, the AVX2 kernels,
  which the committed run used) where the CPU has AVX2, else to :data:`OPENBLAS_BASELINE` (``Nehalem``,
  SSE4.2, which every CPU that NumPy 2.4's own baseline (``X86_V2``) runs on has).
  ``tests/test_numerics.py`` checks with ``threadpoolctl`` that OpenBLAS runs the core type pinned.

``make check-repro`` (:mod:`gptd3.tools.check_repro`) measures what a narrower instruction set changes.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import MutableMapping
from pathlib import Path

THREADS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
NUMPY_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
"""NumPy 2.4's dispatch targets above AVX2 (another NumPy may name them otherwise: the test fails then)."""
OPENBLAS_AVX2 = "Haswell"
"""OpenBLAS's core type pinned where the CPU has AVX2 (its AVX2 + FMA kernels, on any AVX2 CPU, AVX-512 or not)."""
OPENBLAS_BASELINE = "Nehalem"
"""OpenBLAS's core type pinned where the CPU lacks AVX2 (SSE4.2 kernels, NumPy's own baseline)."""


def _has_avx2() -> bool:
    """Whether this CPU has AVX2 (Linux: ``/proc/cpuinfo``; elsewhere assumed not, the safe answer)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return any(line.startswith("flags") and "avx2" in line.split() for line in text.splitlines())


def pins() -> dict[str, str]:
    """The pinned value of every variable, for this CPU."""
    isa = "avx2" if _has_avx2() else "default"
    out = {"ATEN_CPU_CAPABILITY": isa, "MKL_CBWR": "AVX2" if isa == "avx2" else "COMPATIBLE"}
    out["NPY_DISABLE_CPU_FEATURES"] = NUMPY_AVX512
    out["OPENBLAS_CORETYPE"] = OPENBLAS_AVX2 if isa == "avx2" else OPENBLAS_BASELINE
    out.update(dict.fromkeys(THREADS, "1"))
    return out


def _cpu_model() -> str:
    """The CPU's model name, family and model number as Linux reports them (``/proc/cpuinfo``; a virtual
    machine may name only the vendor's line, "AMD EPYC", so the numbers tell generations apart), else the
    platform's processor string."""
    try:
        fields = dict(ln.split(":", 1) for ln in Path("/proc/cpuinfo").read_text().split("\n\n")[0].splitlines())
    except (OSError, ValueError):
        return platform.processor() or platform.machine()
    get = {k.strip(): v.strip() for k, v in fields.items()}.get
    return f"{get('model name', platform.machine())} (family {get('cpu family', '?')}, model {get('model', '?')})"


def machine() -> dict[str, object]:
    """Which machine and code paths a stage ran on, for its metrics (two runs can then say whether they
    shared them): the CPU model, its core count, whether it has AVX2 and AVX-512, and the kernels NumPy and
    (where the stage loaded it) torch ran, and OpenBLAS's core type; the pins make the kernels the same on
    every AVX2 machine, AVX-512 or not.
    Imports NumPy, so call it only after :func:`pin`."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__  # noqa: PLC0415 (lazy: after pin)

    try:
        flags = next(ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("flags")).split()
    except (OSError, StopIteration):
        flags = []
    torch = sys.modules.get("torch")  # not loaded here: a stage without torch ran none of its kernels
    return {
        "cpu": _cpu_model(),
        "cores": usable_cores(),
        "avx2": "avx2" in flags,
        "avx512": "avx512f" in flags,
        "torch_kernels": torch.backends.cpu.get_cpu_capability() if torch is not None else None,
        "numpy_loops": next((t for t in reversed(__cpu_dispatch__) if __cpu_features__.get(t)), "baseline"),
        "openblas_kernels": openblas_kernels(),
    }


def openblas_kernels() -> str | None:
    """The core type whose kernels NumPy's OpenBLAS runs (``threadpoolctl``'s ``architecture``, e.g.
    ``"Haswell"``), None where NumPy links another BLAS. Imports NumPy, so call it only after :func:`pin`."""
    import numpy  # noqa: F401, PLC0415 (lazy: after pin; loads OpenBLAS, which threadpoolctl then finds)
    from threadpoolctl import threadpool_info  # noqa: PLC0415

    return next((lib.get("architecture") for lib in threadpool_info() if lib.get("internal_api") == "openblas"), None)


def pin(environ: MutableMapping[str, str] = os.environ) -> dict[str, str]:
    """Set every pinned variable that ``environ`` does not set yet; returns the values now in force."""
    return {k: environ.setdefault(k, v) for k, v in pins().items()}


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the system reports one (a container's or
    a batch scheduler's share), else the machine's core count."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # no affinity API (macOS, Windows)
        return os.cpu_count() or 1


def resolve_workers(workers: int | str, tasks: int | None = None) -> int:
    """Parallel processes for ``workers`` (``"auto"``: :func:`usable_cores`; a number is capped by them) and
    at most ``tasks``. Each task's result is the same whatever this returns (tests check it)."""
    cores = usable_cores()
    if workers == "auto":
        n = cores
    elif isinstance(workers, int) and not isinstance(workers, bool) and workers > 0:
        n = min(workers, cores)
    else:
        raise ValueError(f'workers: expected "auto" or a whole number > 0, got {workers!r}')
    return max(1, n if tasks is None else min(n, tasks))
