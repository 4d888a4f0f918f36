"""Compare two experiments' outputs, timing aside: ``python tools/compare_results.py OLD NEW``.

A refactor must leave what an experiment computes unchanged. This walks ``OLD`` (e.g.
``results/default`` of the commit before) and ``NEW`` and compares every output they share:

- ``.npz``: the same arrays, bit for bit (NaNs equal); JSON text inside (walk summaries,
  training-state metadata) compared as JSON;
- ``.json``: equal as JSON;
- ``.csv``: equal as tables, cell by cell;
- ``.keras``: the same weights (read from the archive's ``model.weights.h5``);
- ``.md``, ``.urdf``, ``.yaml``, ``.gif`` and ``.png``: equal text or bytes (Markdown tables
  cell by cell, whatever their padding);

where every value measured by a clock is left out: the keys, columns and arrays named in
``TIMING``, and in Markdown every number on a line that speaks of time (``TIMED_LINE``).
``logs/``, ``benchmarks/`` and figures drawn from timings (``TIMED_FILES``) are skipped.
Prints one line per difference and a summary; exits 1 if anything differs or a file of
``OLD`` is missing from ``NEW``.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import sys
import zipfile
from collections import Counter
from pathlib import Path

import numpy as np

TIMING = {
    # walk summaries and tables (s, ms)
    "T_s",
    "T_wall_s",
    "T_paced_s",
    "T_paced_fresh_s",
    "compute_s",
    "physics_s",
    "other_s",
    "plan_ms_median",
    # run records
    "plan_s",
    "wall_s",
    # walk records
    "cycle_compute_s",
    # training metrics
    "wall_seconds",
    "train_seconds",
    "steps_per_second",
    "member_steps_per_second",
    "us_per_member_step",
}
TIMED_FILES = {"figures/fig8.png"}  # T per milestone: drawn from wall-clock times
SKIPPED_DIRS = {"logs", "benchmarks", ".cache"}
TIMED_LINE = re.compile(
    r"\bT\b|wall|paced|compute|plan(ning)? |\bms\b|member-step|seconds|Fig\. 8", re.I
)
NUMBER = re.compile(r"[-+]?\d+(\.\d+)?([eE][-+]?\d+)?")


def without_timing(value):
    """``value`` (parsed JSON) with every timing key removed, recursively."""
    if isinstance(value, dict):
        return {k: without_timing(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [without_timing(v) for v in value]
    return value


def _json_text(array: np.ndarray):
    if array.dtype.kind == "U" and array.ndim == 0:
        try:
            return without_timing(json.loads(str(array)))
        except ValueError:
            return None
    return None


def compare_npz(old: Path, new: Path) -> list[str]:
    a, b = np.load(old, allow_pickle=False), np.load(new, allow_pickle=False)
    keys_a, keys_b = set(a.files) - TIMING, set(b.files) - TIMING
    problems = [f"arrays only in old: {sorted(keys_a - keys_b)}"] if keys_a - keys_b else []
    if keys_b - keys_a:
        problems.append(f"arrays only in new: {sorted(keys_b - keys_a)}")
    for key in sorted(keys_a & keys_b):
        x, y = a[key], b[key]
        jx, jy = _json_text(x), _json_text(y)
        if jx is not None or jy is not None:
            if jx != jy:
                problems.append(f"{key}: JSON differs")
        elif x.shape != y.shape or x.dtype != y.dtype:
            problems.append(f"{key}: {x.dtype}{x.shape} against {y.dtype}{y.shape}")
        elif not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
            diff = np.abs(x.astype(float) - y.astype(float)) if x.dtype.kind in "fiu" else None
            worst = f" (largest difference {np.nanmax(diff):.3g})" if diff is not None else ""
            problems.append(f"{key}: values differ{worst}")
    return problems


def compare_json(old: Path, new: Path) -> list[str]:
    a = without_timing(json.loads(old.read_text()))
    b = without_timing(json.loads(new.read_text()))
    if a == b:
        return []
    if isinstance(a, dict) and isinstance(b, dict):
        keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        return [f"JSON differs at {keys}"]
    return ["JSON differs"]


def compare_csv(old: Path, new: Path) -> list[str]:
    import pandas as pd

    a, b = pd.read_csv(old), pd.read_csv(new)
    a = a.drop(columns=[c for c in a.columns if c in TIMING])
    b = b.drop(columns=[c for c in b.columns if c in TIMING])
    if list(a.columns) != list(b.columns) or a.shape != b.shape:
        return [f"columns or shape differ: {list(a.columns)} {a.shape} / {list(b.columns)}"]
    differing = [c for c in a.columns if not a[c].equals(b[c])]
    return [f"columns differ: {differing}"] if differing else []


def _weights(path: Path) -> dict[str, np.ndarray]:
    import h5py

    with zipfile.ZipFile(path) as archive:
        data = archive.read("model.weights.h5")
    out: dict[str, np.ndarray] = {}
    with h5py.File(io.BytesIO(data), "r") as h5:
        h5.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return out


def compare_keras(old: Path, new: Path) -> list[str]:
    a, b = _weights(old), _weights(new)
    if sorted(a) != sorted(b):
        return [f"weight names differ: {sorted(set(a) ^ set(b))}"]
    return [f"weights {k} differ" for k in sorted(a) if not np.array_equal(a[k], b[k])]


CELL_SPLIT = re.compile(r"(?<!\\)\|")


def _cells(line: str) -> list[str]:
    return [c.strip() for c in CELL_SPLIT.split(line)[1:-1]]


def _is_separator(cells: list[str]) -> bool:
    return bool(cells) and all(c and set(c) <= set(":-") for c in cells)


def _masked(text: str) -> list[str]:
    """The lines of a Markdown text as compared: tables by their cells, not the writer's
    padding (a separator row by its alignments); the numbers of a line that speaks of time,
    and those of a table column whose header does, replaced by ``#``."""
    lines = text.splitlines()
    out, timed = [], set()
    for k, line in enumerate(lines):
        if not line.startswith("|"):
            out.append(NUMBER.sub("#", line) if TIMED_LINE.search(line) else line)
            continue
        cells = _cells(line)
        if _is_separator(cells):
            out.append("|" + "|".join("right" if c.endswith(":") else "left" for c in cells))
            continue
        following = _cells(lines[k + 1]) if k + 1 < len(lines) else []
        if _is_separator(following):  # a header: it names the timed columns of its table
            timed = {i for i, c in enumerate(cells) if TIMED_LINE.search(c)}
        else:
            cells = [NUMBER.sub("#", c) if i in timed else c for i, c in enumerate(cells)]
        row = "|" + "|".join(cells) + "|"
        out.append(NUMBER.sub("#", row) if cells and TIMED_LINE.search(cells[0]) else row)
    return out


def compare_text(old: Path, new: Path) -> list[str]:
    a, b = old.read_text(), new.read_text()
    if old.suffix == ".md":
        a_lines, b_lines = _masked(a), _masked(b)
    else:
        a_lines, b_lines = a.splitlines(), b.splitlines()
    if a_lines == b_lines:
        return []
    for i, (x, y) in enumerate(zip(a_lines, b_lines, strict=False), start=1):
        if x != y:
            return [f"line {i} differs:\n    old: {x[:160]}\n    new: {y[:160]}"]
    return [f"{len(a_lines)} lines against {len(b_lines)}"]


def compare_bytes(old: Path, new: Path) -> list[str]:
    return [] if old.read_bytes() == new.read_bytes() else ["bytes differ"]


COMPARERS = {
    ".npz": compare_npz,
    ".json": compare_json,
    ".csv": compare_csv,
    ".keras": compare_keras,
    ".md": compare_text,
    ".urdf": compare_text,
    ".yaml": compare_text,
    ".png": compare_bytes,
    ".gif": compare_bytes,
}


def outputs(root: Path) -> set[str]:
    return {
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_file()
        and p.relative_to(root).parts[0] not in SKIPPED_DIRS
        and not p.name.startswith(".")
    }


def compare(old: Path, new: Path, skip: set[str] = frozenset()) -> tuple[list[str], Counter]:
    """Every difference between the outputs of ``old`` and ``new``, and counts per suffix."""
    problems: list[str] = []
    counts: Counter = Counter()
    a, b = outputs(old), outputs(new)
    for rel in sorted(a - b):
        problems.append(f"{rel}: missing from new")
    for rel in sorted(a & b):
        suffix = Path(rel).suffix
        if rel in TIMED_FILES or rel in skip or suffix not in COMPARERS:
            counts["skipped"] += 1
            continue
        counts[suffix] += 1
        problems += [f"{rel}: {p}" for p in COMPARERS[suffix](old / rel, new / rel)]
    counts["only in new"] = len(b - a)
    return problems, counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--skip", nargs="*", default=[], help="relative paths not to compare")
    args = parser.parse_args(argv)
    for root in (args.old, args.new):
        if not root.is_dir():
            parser.error(f"{root}: no such results directory")
    problems, counts = compare(args.old, args.new, set(args.skip))
    for line in problems:
        print(line)
    summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    verdict = "identical" if not problems else f"{len(problems)} differences"
    print(f"compare_results: {verdict} ({summary})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
