"""The numerical kernels that PIQP, OpenBLAS and numpy choose by the CPU, pinned alike on every
x86-64 CPU with AVX2 and FMA, so that a run's results do not depend on whether its machine
also has AVX-512.

PIQP's wheel holds three builds (plain, AVX2 and AVX-512) and loads the widest the CPU runs;
OpenBLAS picks its kernels by the CPU's model; numpy sends some ufuncs to AVX-512 code
(X86_V4). Each rounds otherwise, and a closed-loop walk turns one ulp into another walk.
Measured on an AVX2 machine (runs of the default profile): PIQP's plain build against its
AVX2 build changed every one of six runs, OpenBLAS's Nehalem kernels against its Haswell ones
one of four, numpy without its AVX2 code none of four. So :func:`pin` (called when
``paperrepro`` is imported, before it imports numpy or PIQP) loads PIQP's AVX2 build and sets
``OPENBLAS_CORETYPE=Haswell`` and ``NPY_DISABLE_CPU_FEATURES`` (numpy's AVX-512 groups off)
for this process and every process it starts (the workflow's jobs inherit them from
Snakemake, which imports the package when it reads the Snakefile). A value already in the
environment is kept; ``PAPERREPRO_NATIVE_KERNELS=1`` pins nothing. A process that loaded numpy
or PIQP before importing ``paperrepro`` keeps what they chose: :func:`in_effect` tells.
"""

from __future__ import annotations

import os
import sys
import types
from collections.abc import MutableMapping
from pathlib import Path

ENVIRONMENT = {
    "OPENBLAS_CORETYPE": "Haswell",  # OpenBLAS's AVX2 kernels, read when the library loads
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy's AVX-512 code
}
NATIVE = "PAPERREPRO_NATIVE_KERNELS"  # "1": let the libraries choose by the CPU
REQUIRED_FLAGS = frozenset({"avx2", "fma"})
PIQP_BUILDS = ("piqp_python", "piqp_python_avx2", "piqp_python_avx512")  # PIQP's wheel


def cpu_flags(cpuinfo: str | os.PathLike[str] = "/proc/cpuinfo") -> frozenset[str]:
    """The CPU's feature flags as Linux lists them (none where it does not)."""
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.startswith("flags"):
            return frozenset(line.partition(":")[2].split())
    return frozenset()


def piqp_instruction_set(avx2: bool, avx512f: bool) -> types.ModuleType:
    """A stand-in for ``piqp.instruction_set``, the CPU check PIQP's ``__init__`` reads to
    pick its build: with it in ``sys.modules`` first, PIQP loads the build these flags name."""
    module = types.ModuleType("piqp.instruction_set", "PIQP's build, as paperrepro pins it")
    module.avx2 = avx2
    module.avx512f = avx512f
    return module


def pin(
    environ: MutableMapping[str, str] = os.environ,
    modules: MutableMapping[str, object] = sys.modules,
    flags: frozenset[str] | None = None,
) -> bool:
    """Pin the kernels (module docstring) in ``environ`` and ``modules``; False where nothing
    is pinned: a CPU without AVX2 and FMA, or ``PAPERREPRO_NATIVE_KERNELS=1``. PIQP's build is
    pinned only if PIQP is not loaded yet."""
    if environ.get(NATIVE) == "1":
        return False
    if not REQUIRED_FLAGS <= (cpu_flags() if flags is None else flags):
        return False
    for key, value in ENVIRONMENT.items():
        environ.setdefault(key, value)
    if "piqp" not in modules:
        modules.setdefault("piqp.instruction_set", piqp_instruction_set(True, False))
    return True


def in_effect() -> dict[str, object]:
    """What this process runs: numpy's dispatched SIMD groups, OpenBLAS's kernels and PIQP's
    build (None for a library not loaded or not found)."""
    numpy_simd = openblas = None
    if "numpy" in sys.modules:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        numpy_simd = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
        try:
            from threadpoolctl import threadpool_info  # scikit-learn's, pinned
        except ImportError:
            pools = []
        else:
            pools = threadpool_info()
        blas = [i for i in pools if i.get("internal_api") == "openblas"]
        openblas = blas[0].get("architecture") if blas else None
    piqp = [b for b in PIQP_BUILDS if f"piqp.{b}" in sys.modules]
    return {"numpy_simd": numpy_simd, "openblas": openblas, "piqp": piqp[0] if piqp else None}
