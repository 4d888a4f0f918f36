"""How the workflow cuts its work into jobs: consecutive slices of runs or of folds.

Neither slicing changes a result: a run depends only on its index and a fold only on its
index (tests/experiments/test_datagen.py, tests/learning/test_trainer.py). This module
imports nothing heavier than the standard library, so the config and the Snakefile can use it.
"""

from __future__ import annotations


def slices(count: int, per_job: int) -> list[range]:
    """``0..count-1`` in consecutive slices of ``per_job`` (the last one shorter).

    Slice ``c`` is ``[c * per_job, (c + 1) * per_job)`` whatever ``count`` is, so a larger or
    smaller count changes the last slice only.
    """
    if count < 0 or per_job < 1:
        raise ValueError(f"count={count}, per_job={per_job}: expected count >= 0 and per_job >= 1")
    return [range(a, min(a + per_job, count)) for a in range(0, count, per_job)]


def fold_chunks(folds: int, folds_per_job: int | None) -> list[range]:
    """A joint's folds ``0..folds-1`` as the training jobs' chunks (``train.folds_per_job``;
    None: all in one)."""
    return slices(folds, folds_per_job or max(folds, 1))


def chunk_name(chunk: range) -> str:
    """``folds{first}-{last}``: a chunk's folder under its milestone."""
    return f"folds{chunk.start}-{chunk.stop - 1}"


__all__ = ["chunk_name", "fold_chunks", "slices"]
