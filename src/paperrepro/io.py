"""File output at the edges of the pipeline: every write is atomic (temporary name, then rename)."""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file beside ``path`` and move it onto ``path`` only on success.

    An exception or an interruption inside the block leaves ``path`` untouched (a previous
    version stays, a missing one stays missing) and removes the temporary file. The file gets
    the mode a plain ``open`` would give it (0666 less the umask), not mkstemp's private 0600,
    so results on a shared machine stay readable to whom the user's umask allows.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    tmp = Path(tmp_name)
    # The umask can only be read by setting it: set it back at once.
    umask = os.umask(0o077)
    os.umask(umask)
    try:
        with os.fdopen(fd, mode) as handle:
            os.fchmod(handle.fileno(), 0o666 & ~umask)
            yield handle
            handle.flush()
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
