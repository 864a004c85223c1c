"""Do the pinned numerical paths hold under a narrower instruction set? ``python -m gptd3.tools.check_repro``
(``make check-repro``).

Reruns the smoke profile's stages synthesize, fit_gp and train_stage1 three times, each into its own
temporary root, through the stage runner (which pins the numerical paths, :mod:`gptd3.core.numerics`): once as
the runner pins them (``pinned``), once with :data:`NARROW` set on top (``narrow``: MKL and oneDNN told
that the CPU has a narrower instruction set; ``--aten`` tells torch's own kernels so too, ``--numpy``
NumPy's loops), and once with OpenBLAS on another core type (``openblas``, :data:`NARROW_OPENBLAS`: this
overrides a pin, so it shows what the pin protects against). It compares every metric of ``narrow`` and of
``openblas`` with ``pinned`` as :mod:`gptd3.tools.compare_metrics` does (timings and the machine record
left out). Prints a line per comparison and each differing key; exits 0 when ``pinned`` and ``narrow``
are identical, 1 when they differ (what ``openblas`` moves is reported, not judged: it is expected to
differ), 2 when a stage failed. ``--keep`` keeps the roots (for ``compare_metrics`` or a look at the
executed notebooks); ``--no-openblas`` skips the third run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gptd3.core.numerics import NUMPY_AVX512
from gptd3.core.paths import find_repo
from gptd3.tools.compare_metrics import METRICS, compare

STAGES = ("synthesize", "fit_gp", "train_stage1")
"""The stages rerun: physics data, the GP fit and TD3 training (each reads the one before)."""

NARROW = {
    "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",  # MKL may use no AVX (its pinned MKL_CBWR branch should make this moot)
    "ONEDNN_MAX_CPU_ISA": "SSE41",  # oneDNN (torch's mkldnn kernels) likewise
}
"""The ``narrow`` setting: what a CPU with a narrower instruction set would make each library choose."""

NARROW_ATEN = {"ATEN_CPU_CAPABILITY": "default"}
"""Added by ``--aten``: torch's own kernels in plain C++ instead of AVX2. This overrides the runner's pin
(an explicit value is kept), so it shows what the pin protects against, and is expected to differ."""

NARROW_NUMPY = {"NPY_DISABLE_CPU_FEATURES": f"X86_V3 {NUMPY_AVX512}"}
"""Added by ``--numpy``: NumPy's SIMD loops at its baseline (no AVX2 target either), as on a CPU without AVX2.
This overrides the runner's pin (which turns off only the AVX-512 targets), and is expected to differ."""


NARROW_OPENBLAS = {"OPENBLAS_CORETYPE": "Sandybridge"}
"""The ``openblas`` setting: OpenBLAS's AVX kernels (no AVX2, no FMA) instead of the pinned ``Haswell``, as
another CPU generation would make OpenBLAS choose other kernels. Overrides a pin: expected to differ."""


def run_setting(name: str, extra: dict[str, str], root: Path, repo: Path, profile: str = "smoke") -> bool:
    """Run every stage of :data:`STAGES` into ``root`` with ``extra`` in the environment; False when one fails
    (its runner output is printed)."""
    env = {**os.environ, **extra}
    for stage in STAGES:
        t0 = time.perf_counter()
        print(f"check-repro: {name}: {stage} ...", file=sys.stderr, flush=True)
        proc = subprocess.run(
            [sys.executable, "-m", "gptd3.run", stage, "--profile", profile, "--root", str(root)],
            cwd=repo,
            env=env,
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            print(f"check-repro: {name}: {stage} failed (exit {proc.returncode})", file=sys.stderr)
            return False
        print(f"check-repro: {name}: {stage} done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return True


def verdict(root_a: Path, root_b: Path, names: tuple[str, str] = ("pinned", "narrow")) -> tuple[list[str], int]:
    """The report lines comparing two run roots' metrics and the exit code (0: identical, 1: some differ)."""
    diffs = compare(root_a, root_b)
    n = len([p for p in (root_a / METRICS).rglob("*.json") if p.name != "timings.json"])
    if not diffs:
        return [f"check-repro: {names[0]} and {names[1]}: every metric identical ({n} metric files)"], 0
    head = f"check-repro: {names[0]} and {names[1]}: {len(diffs)} differing keys ({n} metric files):"
    return [head, *(f"  {d}" for d in diffs)], 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", action="store_true", help="keep the two run roots (their paths are printed)")
    parser.add_argument("--aten", action="store_true", help="narrow torch's own kernels too (ATEN_CPU_CAPABILITY)")
    parser.add_argument("--numpy", action="store_true", help="narrow NumPy's loops too (NPY_DISABLE_CPU_FEATURES)")
    parser.add_argument("--no-openblas", action="store_true", help="skip the run on another OpenBLAS core type")
    args = parser.parse_args(argv)
    narrow = NARROW | (NARROW_ATEN if args.aten else {}) | (NARROW_NUMPY if args.numpy else {})
    settings = {"pinned": {}, "narrow": narrow} | ({} if args.no_openblas else {"openblas": NARROW_OPENBLAS})
    repo = find_repo()
    tmp = Path(tempfile.mkdtemp(prefix="check_repro_"))
    roots = {name: tmp / name for name in settings}
    shown = " ".join(f"{k}={v}" for k, v in settings["narrow"].items())
    print(f"check-repro: smoke stages {', '.join(STAGES)}; narrow: {shown}", file=sys.stderr)
    try:
        for name, extra in settings.items():
            if not run_setting(name, extra, roots[name], repo):
                return 2
        lines, code = verdict(roots["pinned"], roots["narrow"])
        print("\n".join(lines))
        if "openblas" in settings:
            moved, _ = verdict(roots["pinned"], roots["openblas"], ("pinned", "openblas"))
            why = f"(OPENBLAS_CORETYPE={NARROW_OPENBLAS['OPENBLAS_CORETYPE']} overrides a pin: expected to differ)"
            print("\n".join([f"{moved[0]} {why}", *moved[1:]]))
        return code
    finally:
        if args.keep:
            print(f"check-repro: runs kept in {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
