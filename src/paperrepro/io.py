"""Output at the edges of the pipeline: every file write is atomic (temporary name, then
rename); log records go to stderr as bare lines (:func:`log_to_stderr`)."""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import sys
import tempfile
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO


def _plain_mode() -> int:
    """The mode a plain ``open`` gives a new file: 0666 less the umask."""
    umask = os.umask(0o077)  # the umask can only be read by setting it: set it back at once
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same suffix), moved onto ``path`` on success.

    The block writes to the yielded path (for writers that take a file name, such as
    ``keras.saving.save_model``, which wants a ``.keras`` name). An exception or an
    interruption leaves ``path`` untouched (a previous version stays, a missing one stays
    missing) and removes the temporary file. The file gets the mode a plain ``open`` would
    give it (0666 less the umask), not mkstemp's private 0600, so results on a shared machine
    stay readable to whom the user's umask allows.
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
        os.chmod(tmp, _plain_mode())
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """:func:`atomic_path`, opened: a handle on the temporary file, which replaces ``path``
    only when the block completes."""
    with atomic_path(path) as tmp, open(tmp, mode) as handle:
        yield handle


class NotWritableError(PermissionError):
    """An output that cannot be written: its directory is read-only (one line naming it)."""


def _not_writable(target: Path, exc: OSError) -> NotWritableError:
    """The one-line error for ``target``, naming the directory that refused the write: the
    nearest one that exists, since a missing folder is created under it."""
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return NotWritableError(
        f"{folder}: not writable ({exc.strerror}): expected a directory this user may write "
        f"{target.name} into"
    )


# Refusals of the file system, as opposed to a full disk or a bad path: the directory's mode
# or a read-only mount.
_REFUSED = (errno.EACCES, errno.EPERM, errno.EROFS)


@contextlib.contextmanager
def _refusals_named(path: str | os.PathLike[str]) -> Iterator[None]:
    """Turn the file system's refusal to write ``path`` into :class:`NotWritableError`."""
    try:
        yield
    except OSError as exc:
        if exc.errno in _REFUSED:
            raise _not_writable(Path(path), exc) from None
        raise


def save_npz(path: str | os.PathLike[str], **arrays) -> None:
    """Write arrays to a compressed ``.npz`` at ``path`` atomically.

    A read-only directory raises :class:`NotWritableError` naming it.
    """
    import numpy as np

    with _refusals_named(path), atomic_write(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)


_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a member first, or an empty archive
_NPY_MAGIC = b"\x93NUMPY"


def load_npz(
    path: str | os.PathLike[str],
    error: type[Exception],
    noun: str,
    missing_hint: str = "",
    *,
    tag: str | int | None = None,
) -> dict:
    """Every array of the ``.npz`` at ``path``, read eagerly (no pickles).

    Every failure is one line naming the file: a missing file raises
    ``error("{path}: no such {noun}{missing_hint}")``; an unreadable, truncated, damaged or
    foreign one ``error("{path}: not a readable {noun}: ...")``; and, when ``tag`` is given,
    a file whose ``format`` array is not that tag ``error("{path}: not a {noun}:
    format=...: expected ...")``.
    """
    path = Path(path)
    unreadable = f"{path}: not a readable {noun}"
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(_NPY_MAGIC))
            if not head.startswith(_ZIP_MAGIC):
                found = (
                    "an empty file"
                    if not head
                    else "a single .npy array"
                    if head == _NPY_MAGIC
                    else "other data"
                )
                raise error(f"{unreadable}: expected a .npz (zip) archive, found {found}")
            handle.seek(0)
            raw = _read_members(handle, error, unreadable)
    except error:
        raise
    except FileNotFoundError:
        raise error(f"{path}: no such {noun}{missing_hint}") from None
    except OSError as exc:  # a directory, no permission to read, an I/O error
        raise error(f"{unreadable}: {exc.strerror or type(exc).__name__}") from None
    if tag is not None:
        found = raw["format"].item() if "format" in raw and raw["format"].shape == () else None
        if found != tag or type(found) is not type(tag):
            raise error(f"{path}: not a {noun}: format={found!r}: expected {tag!r}")
    return raw


def _read_members(handle: IO[bytes], error: type[Exception], unreadable: str) -> dict:
    import numpy as np

    try:
        data = np.load(handle, allow_pickle=False)
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise error(f"{unreadable}: damaged or truncated archive ({exc})") from None
    out = {}
    with data:
        for key in data.files:
            try:
                out[key] = data[key]
            except ValueError as exc:
                if "allow_pickle" in str(exc):  # numpy's message suggests loading it unsafely
                    raise error(
                        f"{unreadable}: array {key!r} holds Python objects, which are never "
                        f"unpickled: expected plain arrays"
                    ) from None
                raise error(f"{unreadable}: array {key!r} is damaged ({exc})") from None
            # A damaged member fails in zlib, zipfile or numpy's header parser, whose
            # exceptions share no base but Exception.
            except Exception as exc:
                raise error(
                    f"{unreadable}: array {key!r} is damaged ({type(exc).__name__})"
                ) from None
    return out


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically; a read-only directory raises
    :class:`NotWritableError` naming it."""
    with _refusals_named(path), atomic_write(path, "w") as handle:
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


def source_commit(directory: str | os.PathLike[str]) -> str:
    """Which source made an output: ``commit <sha>`` of the git checkout holding
    ``directory``, with ``, with uncommitted changes`` if tracked files differ from it, or
    ``no git commit`` outside a checkout (or without git)."""
    import subprocess

    def git(*args: str) -> str | None:
        try:
            run = subprocess.run(
                ["git", "-C", str(directory), *args], capture_output=True, text=True, timeout=30
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return run.stdout.strip() if run.returncode == 0 else None

    sha = git("rev-parse", "HEAD")
    if not sha:
        return "no git commit"
    changed = git("status", "--porcelain", "--untracked-files=no")
    return f"commit {sha}" + (", with uncommitted changes" if changed else "")
