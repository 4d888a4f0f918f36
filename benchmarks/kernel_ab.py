"""Two versions of the fused kernel (``mlp_epoch.cc``), timed in turn in one process.

Each version is a git revision (its ``src/paperrepro/learning/mlp_epoch.cc``) or a file; the
default is HEAD against the working tree. Each round times both, A then B, as
``benchmarks/train_step.py`` times the trainer's group (:func:`train_step.time_stacked`: K = 4
members from Keras' initialisation, ``--epochs`` epochs after a first, 1881 steps an epoch,
one thread), with the version's build swapped in by
:func:`paperrepro.learning.fused_adam.kernel_from`. The clock of these shared cores drifts by
10-30% within minutes, and a round's two figures are seconds apart: their ratio B / A is the
measurement, its median over ``--rounds`` the result. Both versions start from the same
weights and samples, so equal bits give equal digests of the trained weights and Adam's
variables (``same_bits``): a change meant to keep Keras' bits must show ``true``.

Last stdout line: JSON with ``a``, ``b`` (the versions), ``a_us_per_member_step`` and
``b_us_per_member_step`` (medians of the rounds), ``ratio`` (the median of the rounds' B / A;
below 1: B is faster), ``ratios`` (each round's) and ``same_bits``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from paperrepro.learning import fused_adam  # numpy only: Keras is not imported before configure
from paperrepro.learning.backend import configure

REPO = Path(__file__).resolve().parents[1]
KERNEL = "src/paperrepro/learning/mlp_epoch.cc"
WORKTREE = "worktree"  # the working tree's file


def source(version: str, directory: Path) -> Path:
    """The kernel's source of ``version``: ``worktree``, a file, or a git revision."""
    if version == WORKTREE:
        return REPO / KERNEL
    path = Path(version)
    if path.is_file():
        return path
    shown = subprocess.run(
        ["git", "-C", str(REPO), "show", f"{version}:{KERNEL}"],
        capture_output=True,
        text=True,
        check=False,
    )
    if shown.returncode != 0:
        raise SystemExit(
            f"{version!r}: expected {WORKTREE!r}, a file or a git revision with {KERNEL} "
            f"({shown.stderr.strip().splitlines()[-1:] or 'git failed'})"
        )
    out = directory / f"{version.replace('/', '_')}.cc"
    out.write_text(shown.stdout)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", nargs="?", default="HEAD", help="version A (default HEAD)")
    parser.add_argument("b", nargs="?", default=WORKTREE, help=f"version B (default {WORKTREE})")
    for v in ("a", "b"):
        parser.add_argument(
            f"--{v}-isa",
            choices=tuple(fused_adam.ISA_FLAGS),
            default=None,
            help=f"instruction set of version {v.upper()}'s build (default: the CPU's widest)",
        )
    parser.add_argument("--rounds", type=int, default=8, help="rounds of A then B")
    parser.add_argument("--epochs", type=int, default=3, help="timed epochs per version a round")
    parser.add_argument("--steps", type=int, default=None, help="steps per epoch (default 1881)")
    args = parser.parse_args()
    if args.rounds < 1 or args.epochs < 1 or (args.steps is not None and args.steps < 1):
        raise SystemExit(
            f"--rounds={args.rounds}, --epochs={args.epochs}, --steps={args.steps}: "
            "expected each >= 1"
        )
    configure("jax", 1)
    sys.path.insert(0, str(REPO / "benchmarks"))
    import train_step

    if not fused_adam.available():
        raise SystemExit(f"the fused kernel is unavailable here: {fused_adam.status()}")
    steps = args.steps or train_step.STEPS
    versions = (args.a, args.b)  # by position: A and B may name the same version
    with tempfile.TemporaryDirectory(prefix="kernel_ab") as tmp:
        sources = [source(v, Path(tmp)) for v in versions]
        isas = (args.a_isa, args.b_isa)
        for path, chosen in zip(sources, isas, strict=True):  # built before the first round
            fused_adam.build(source=path, instruction_set=chosen)
        times: tuple[list[float], list[float]] = ([], [])
        digests: tuple[set[str], set[str]] = (set(), set())
        ratios = []
        for r in range(args.rounds):
            for i in (0, 1):
                with fused_adam.kernel_from(sources[i], isas[i]):
                    timed = train_step.time_stacked(4, steps, args.epochs)
                times[i].append(timed["us_per_member_step"])
                digests[i].add(timed["digest"])
            ratios.append(times[1][-1] / times[0][-1])
            print(
                f"round {r + 1} of {args.rounds}: A {times[0][-1]:.3f}, "
                f"B {times[1][-1]:.3f} us/member-step, B / A {ratios[-1]:.3f}",
                flush=True,
            )
    a_us, b_us = (float(np.median(t)) for t in times)
    ratio = float(np.median(ratios))
    same = digests[0] == digests[1] and len(digests[0]) == 1
    print(
        f"A {args.a}: {a_us:.3f}, B {args.b}: {b_us:.3f} us/member-step (medians); "
        f"B / A {ratio:.3f} (median of {args.rounds} rounds); "
        f"{'the same bits' if same else 'different bits'}"
    )
    result = {
        "benchmark": "kernel_ab",
        "a": args.a,
        "b": args.b,
        "a_isa": args.a_isa or fused_adam.isa(),
        "b_isa": args.b_isa or fused_adam.isa(),
        "a_us_per_member_step": round(a_us, 3),
        "b_us_per_member_step": round(b_us, 3),
        "ratio": round(ratio, 4),
        "ratios": [round(x, 4) for x in ratios],
        "same_bits": same,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
