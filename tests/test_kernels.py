"""PIQP's, OpenBLAS's and numpy's kernels pinned alike on CPUs with AVX2 (paperrepro.kernels):
the settings, and their effect in a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from paperrepro.kernels import ENVIRONMENT, NATIVE, cpu_flags, pin

AVX2 = frozenset({"avx2", "fma", "sse2"})
HAS_AVX2 = {"avx2", "fma"} <= cpu_flags()


def test_pin_sets_the_environment_and_picks_piqps_avx2_build() -> None:
    environ: dict = {}
    modules: dict = {}
    assert pin(environ, modules, AVX2)
    assert environ == {
        "OPENBLAS_CORETYPE": "Haswell",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    }
    stand_in = modules["piqp.instruction_set"]
    assert (stand_in.avx2, stand_in.avx512f) == (True, False)


def test_pin_keeps_what_is_set_and_pins_nothing_where_it_should_not() -> None:
    environ = {"OPENBLAS_CORETYPE": "Zen"}
    assert pin(environ, {}, AVX2)
    assert environ["OPENBLAS_CORETYPE"] == "Zen"  # the user's value stays
    assert environ["NPY_DISABLE_CPU_FEATURES"] == ENVIRONMENT["NPY_DISABLE_CPU_FEATURES"]
    for environ, flags in (({NATIVE: "1"}, AVX2), ({}, frozenset({"sse2", "avx"}))):
        modules: dict = {}
        assert not pin(environ, modules, flags)
        assert environ in ({NATIVE: "1"}, {}) and modules == {}
    loaded = {"piqp": object()}  # PIQP already loaded: its build is what it is
    assert pin({}, loaded, AVX2) and set(loaded) == {"piqp"}


def test_cpu_flags_read_linux_cpuinfo(tmp_path) -> None:
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\nbugs\t\t: x\n")
    assert cpu_flags(info) == {"fpu", "sse2", "avx2", "fma"}
    assert cpu_flags(tmp_path / "missing") == frozenset()


def _in_effect(code: str, **env: str) -> dict:
    """paperrepro.kernels.in_effect() in a fresh process after ``code``."""
    script = f"{code}\nimport json\nfrom paperrepro.kernels import in_effect\n"
    script += "print(json.dumps(in_effect()))"
    clean = {k: v for k, v in os.environ.items() if k not in ENVIRONMENT and k != NATIVE}
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env={**clean, **env}
    )
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not HAS_AVX2, reason="this CPU has no AVX2 and FMA: nothing is pinned")
def test_a_fresh_process_runs_the_pinned_kernels() -> None:
    pinned = _in_effect("import paperrepro, numpy, piqp")
    assert pinned["openblas"] == "Haswell" and pinned["piqp"] == "piqp_python_avx2"
    assert not {"X86_V4", "AVX512_ICL", "AVX512_SPR"} & set(pinned["numpy_simd"])
    # The same mechanism picks what it is told: OpenBLAS's Nehalem kernels from the
    # environment, PIQP's plain build from a stand-in check.
    told = _in_effect(
        "import sys\nfrom paperrepro.kernels import piqp_instruction_set\n"
        "sys.modules['piqp.instruction_set'] = piqp_instruction_set(False, False)\n"
        "import numpy, piqp",
        OPENBLAS_CORETYPE="Nehalem",
    )
    assert told["openblas"] == "Nehalem" and told["piqp"] == "piqp_python"
