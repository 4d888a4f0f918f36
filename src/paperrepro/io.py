"""Output at the edges of the pipeline: every file write is atomic (temporary name, then
rename); log records go to stderr as bare lines (:func:`log_to_stderr`)."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file beside ``path`` and move it onto ``path`` only on success.

    An exception or an interruption inside the block leaves ``path`` untouched (a previous
    version stays, a missing one stays missing) and removes the temporary file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same suffix), moved onto ``path`` on success.

    For writers that take a file name rather than a handle (``keras.saving.save_model`` wants
    a ``.keras`` name). The block writes to the yielded path; an exception or an
    interruption leaves ``path`` untouched and removes the temporary file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_npz(path: str | os.PathLike[str], **arrays) -> None:
    """Write arrays to a compressed ``.npz`` at ``path`` atomically."""
    import numpy as np

    with atomic_write(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)


def load_npz(
    path: str | os.PathLike[str], error: type[Exception], noun: str, missing_hint: str = ""
) -> dict:
    """Every array of the ``.npz`` at ``path``, read eagerly (no pickles).

    A missing file raises ``error("{path}: no such {noun}{missing_hint}")``; a truncated or
    foreign one ``error("{path}: not a readable {noun} (...)")``: one line naming the file.
    """
    import numpy as np

    path = Path(path)
    try:
        with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise error(f"{path}: no such {noun}{missing_hint}") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else ""
        raise error(f"{path}: not a readable {noun} ({type(exc).__name__}: {msg})") from None


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_write(path, "w") as handle:
        handle.write(text)


class _StderrLines(logging.StreamHandler):
    """Each record's message as one line on the current ``sys.stderr``.

    The stream is looked up at every record, not when the handler is made, so a workflow
    script that points ``sys.stderr`` at its rule's log file gets the lines there.
    """

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(logging.Formatter("%(message)s"))
        self.quiet: tuple[str, ...] = ()

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass  # always the current sys.stderr

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING and any(
            record.name == q or record.name.startswith(q + ".") for q in self.quiet
        ):
            return False
        return super().filter(record)


def log_to_stderr(quiet: Iterable[str] = ()) -> None:
    """Show the package's INFO records (progress) and everyone's warnings on stderr, one line
    each, message only; below WARNING, the loggers named in ``quiet`` and their children are
    left out (e.g. ``paperrepro.sim.walker``'s per-cycle lines when many walks run).

    Idempotent: a second call re-sets ``quiet`` on the same handler instead of adding one.
    """
    root = logging.getLogger()
    handler = next((h for h in root.handlers if isinstance(h, _StderrLines)), None)
    if handler is None:
        handler = _StderrLines()
        root.addHandler(handler)
    handler.quiet = tuple(quiet)
    logging.getLogger("paperrepro").setLevel(logging.INFO)
