"""Whether the FMA pipes can take square roots off the divider in Adam's update.

Adam gives Keras' bits only with a correctly rounded square root and division per weight, and
on AMD Zen 3 both run on the one divider (``benchmarks/adam_floor.py``, ``sqrt_div_alone``).
This benchmark times, outside the kernel, the arithmetic of the cheapest loop the update
could have: a catch-up of zero-input rows, ``--steps`` (4) Adam steps of zero gradient in
registers per load and store, over Table 4's output kernel (48 x 240 weights), in XLA's
floating-point mode (``benchmarks/divider.cc``, built with the kernel's flags):

- ``divider``: the square root from ``vsqrtps`` (the baseline);
- ``fma_1_of_4`` .. ``fma_4_of_4``: that many of each four vectors with the square root on
  the FMA pipes instead (the estimate of ``rsqrt``, two corrections and an exact test of the
  residual, ``vsqrtps`` where the test fails);
- ``alone``: the divider's work and nothing else, ``w -= m / (sqrt(v) + epsilon)`` over the
  arrays.

Each is timed in ``--passes`` (41) passes, the variants in turn within each pass, and
reported as its median in ns per vector (eight weights) and step, with its ratio to
``divider`` and whether its weights and moments equal ``divider``'s bit for bit. With
``--check`` (the default) the FMA root is first compared with ``vsqrtps`` for every positive
normal float32 (about 6 s here), or for the bit patterns in ``--check-range=LO:HI`` (hex).

Last stdout line: JSON with ``ns_per_vector_step`` and ``ratio`` per variant, ``same_bits``,
``divider_changed`` (the share of each of w, m and v that the divider's steps changed, so
that equal bits cannot come from a loop that does nothing), ``timed_fallbacks`` (the share
of the FMA root's vectors sent to ``vsqrtps`` while timed), and the check's
``check_patterns``, ``check_mismatches`` and ``check_fallback_share``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from paperrepro.learning import fused_adam

SOURCE = Path(__file__).with_name("divider.cc")
N_WEIGHTS = 48 * 240  # Table 4's output kernel
GROUP = 4  # vectors in registers at once (divider.cc's kGroup)
VARIANTS = {"divider": 0, **{f"fma_{q}_of_4": q for q in range(1, GROUP + 1)}, "alone": -1}
# 1 - beta_1, 1 - beta_2, epsilon: paperrepro.learning.model.ADAM_DEFAULTS (not imported:
# that module imports Keras, which this benchmark of C++ loops does not need).
CONSTS = (1.0 - 0.9, 1.0 - 0.999, 1e-7)
NORMALS = (0x00800000, 0x7F800000)  # every positive normal float32


def library():
    """divider.cc compiled as the kernel is (:func:`fused_adam.build`, its cache), loaded."""
    lib = ctypes.CDLL(str(fused_adam.build(source=SOURCE)))
    ptr, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.paperrepro_divider_pass.argtypes = [ctypes.c_int, ptr, ptr, ptr, i64, i64, ptr, ptr]
    lib.paperrepro_divider_pass.argtypes += [ptr, ptr]
    lib.paperrepro_divider_pass.restype = ctypes.c_double
    lib.paperrepro_divider_check.argtypes = [ctypes.c_uint32, ctypes.c_uint32, ptr]
    lib.paperrepro_divider_check.restype = ctypes.c_int64
    return lib


def _ptr(x: np.ndarray) -> int:
    return x.ctypes.data


def state(n: int, steps: int, seed: int = 1):
    """Weights, moments and step sizes of the sizes Adam sees in training: w ~ 0.1 N(0, 1),
    m ~ 1e-3 N(0, 1), v log-normal around e^-14, alpha about 1e-3."""
    rng = np.random.default_rng(seed)
    w = (0.1 * rng.standard_normal(n)).astype("float32")
    m = (1e-3 * rng.standard_normal(n)).astype("float32")
    v = np.exp(3.0 * rng.standard_normal(n) - 14.0).astype("float32")
    alphas = (1e-3 * (1.0 + 0.01 * np.arange(steps))).astype("float32")
    return w, m, v, alphas


def time_variants(lib, n: int, steps: int, passes: int) -> dict:
    """Each variant's pass times (s), final state and fallbacks, the variants in turn."""
    w, m, v, alphas = state(n, steps)
    consts = np.asarray(CONSTS, dtype="float32")
    out = {name: np.empty(3 * n, dtype="float32") for name in VARIANTS}
    seconds: dict[str, list[float]] = {name: [] for name in VARIANTS}
    fallbacks = {name: ctypes.c_int64(0) for name in VARIANTS}
    for _ in range(passes):
        for name, variant in VARIANTS.items():
            s = lib.paperrepro_divider_pass(
                variant, _ptr(w), _ptr(m), _ptr(v), n, steps, _ptr(alphas), _ptr(consts),
                _ptr(out[name]), ctypes.byref(fallbacks[name]),
            )  # fmt: skip
            if s < 0:
                raise SystemExit(f"divider.cc refused variant {variant} with n={n}, steps={steps}")
            seconds[name].append(s)
    return {"seconds": seconds, "out": out, "fallbacks": {k: f.value for k, f in fallbacks.items()}}


def check(lib, lo: int, hi: int) -> dict:
    fallbacks = ctypes.c_int64(0)
    bad = lib.paperrepro_divider_check(lo, hi, ctypes.byref(fallbacks))
    vectors = -(-(hi - lo) // 8)
    return {
        "check_range": [f"{lo:#010x}", f"{hi:#010x}"],
        "check_patterns": hi - lo,
        "check_mismatches": int(bad),
        "check_fallback_share": round(fallbacks.value / vectors, 4),
    }


def _range(text: str) -> tuple[int, int]:
    try:
        lo, hi = (int(part, 16) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO:HI in hex") from None
    if not (0 <= lo < hi <= 0xFFFFFFFF and lo % 8 == 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected 0 <= LO < HI < 2^32, LO % 8 == 0")
    return lo, hi


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4, help="steps per load and store")
    parser.add_argument("--weights", type=int, default=N_WEIGHTS, help="a multiple of 32")
    parser.add_argument("--passes", type=int, default=41)
    parser.add_argument("--check", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--check-range", type=_range, default=NORMALS, metavar="LO:HI")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.passes < 1 or args.weights < 32 or args.weights % 32:
        parser.error(
            f"--steps={args.steps} --passes={args.passes} --weights={args.weights}: "
            "expected steps and passes >= 1, weights a positive multiple of 32"
        )
    if not fused_adam.available():  # this CPU, its compiler: as for the kernel
        raise SystemExit(f"divider.py needs what the fused kernel needs: {fused_adam.status()}")
    try:
        lib = library()
    except fused_adam.FusedAdamUnavailable as exc:
        raise SystemExit(f"divider.py: {exc}") from None
    result: dict = {"benchmark": "divider", "weights": args.weights, "steps": args.steps}
    if args.check:
        result.update(check(lib, *args.check_range))
        print(
            f"FMA root against vsqrtps over {result['check_patterns']:,} bit patterns: "
            f"{result['check_mismatches']} differ, "
            f"{result['check_fallback_share']:.1%} of the vectors fall back"
        )
    timed = time_variants(lib, args.weights, args.steps, args.passes)
    vectors = args.weights // 8 * args.steps
    ns = {k: statistics.median(s) * 1e9 / vectors for k, s in timed["seconds"].items()}
    base = timed["out"]["divider"]
    result["same_bits"] = {}
    for name, variant in VARIANTS.items():
        line = f"{name:11s} {ns[name]:6.3f} ns per vector-step, {ns[name] / ns['divider']:.3f}x"
        if variant > 0:  # the FMA root's shares, against the divider's weights and moments
            same = np.array_equal(timed["out"][name].view("u4"), base.view("u4"))
            result["same_bits"][name] = bool(same)
            line += f", same bits: {same}"
        print(line)
    # Equal bits mean something only if the catch-up moved the state: the share of each of
    # w, m and v that the divider's steps changed.
    start = np.concatenate(state(args.weights, args.steps)[:3]).view("u4").reshape(3, -1)
    moved = base.view("u4").reshape(3, -1) != start
    changed = zip("wmv", moved.mean(axis=1), strict=True)
    result["divider_changed"] = {k: round(float(x), 4) for k, x in changed}
    per_share = args.weights // 8 // GROUP * args.steps * args.passes  # vectors per share q
    result["ns_per_vector_step"] = {k: round(x, 4) for k, x in ns.items()}
    result["ratio"] = {k: round(x / ns["divider"], 4) for k, x in ns.items()}
    result["timed_fallbacks"] = {
        name: round(timed["fallbacks"][name] / (per_share * q), 4)
        for name, q in VARIANTS.items()
        if q > 0
    }
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
