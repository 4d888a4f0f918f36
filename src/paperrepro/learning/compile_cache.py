"""XLA's compiled programs kept between a workflow's jobs, each entry published whole.

A training job compiles about 40 XLA programs (the epoch scan, Keras' weight initialisers,
the evaluation's forward passes), about 2 s of its 7-8 s of fixed cost, and every job of a
run compiles the same ones. JAX's persistent compilation cache (``jax_compilation_cache_dir``)
skips that, and a program loaded from it is the one a fresh compilation gives, so no output
changes (``tests/learning/test_compile_cache.py``). But the installed JAX writes a cache
entry in place and never rewrites one that exists, so a job killed while writing would leave
a truncated entry for every later job, and two jobs could read each other's half-written
entries. :func:`compile_cache` therefore gives JAX a directory of the job's own:

1. the shared entries of ``root/{machine}`` are hard-linked into ``root/.job-{host}-{pid}-*``
   (copied where links are not possible); entries are never modified, so a link is a copy;
2. JAX reads and writes there, for this process only;
3. when the job's work returns, each entry it added is copied under a temporary name into the
   shared directory and renamed into place, so that the shared directory only ever holds
   whole entries; the job's directory is then removed. A job that raised publishes nothing,
   and a killed job leaves its directory behind, which the next job on that host removes.
   An entry that cannot be kept (a full disk) is logged and skipped; the job still succeeds.

``{machine}`` is a digest of the JAX and jaxlib versions, the CPU model and flags and
``XLA_FLAGS``: XLA compiles for the CPU it runs on, so machines of a cluster that differ share
no entry. JAX's own cache key covers the program, its compile options and the flags as well.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

_JOB_PREFIX = ".job-"
log = logging.getLogger(__name__)


def _cpu() -> str:
    """The CPU's model name and flags (Linux), or what ``platform`` knows."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    keep = ("model name", "flags", "Features", "CPU part")
    seen: dict[str, str] = {}
    for line in lines:
        key, _, value = line.partition(":")
        key = key.strip()
        if key in keep and key not in seen:
            seen[key] = value.strip()
    return f"{platform.machine()} " + " | ".join(f"{k}: {v}" for k, v in sorted(seen.items()))


def machine_key() -> str:
    """The shared directory's name for this machine, JAX and XLA flags (16 hex digits)."""
    import jax
    import jaxlib

    text = "\n".join([jax.__version__, jaxlib.__version__, _cpu(), os.environ.get("XLA_FLAGS", "")])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(root: Path) -> None:
    """Remove the job directories this host's killed jobs left behind."""
    prefix = f"{_JOB_PREFIX}{socket.gethostname()}-"
    for path in root.glob(f"{prefix}*"):
        pid = path.name[len(prefix) :].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def _publish(entry: Path, shared: Path) -> None:
    """Copy ``entry`` into ``shared`` under a temporary name, then rename it into place."""
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=shared)
    os.close(fd)
    try:
        shutil.copyfile(entry, tmp)
        os.replace(tmp, shared / entry.name)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def compile_cache(root: str | os.PathLike[str] | None) -> Iterator[Path | None]:
    """Run the ``with`` block with JAX's compilation cache shared through ``root``.

    Call before the process compiles anything, once per process: JAX opens the cache
    directory at its first compilation and keeps it, so a second block in the same process
    would not reach its own. Yields the shared directory, or None (and does nothing) for
    ``root`` None. Every compiled program is kept, however fast it compiled. JAX's settings
    are restored afterwards.
    """
    if root is None:
        yield None
        return
    import jax

    root = Path(root)
    shared = root / machine_key()
    shared.mkdir(parents=True, exist_ok=True)
    _remove_stale(root)
    own = Path(
        tempfile.mkdtemp(prefix=f"{_JOB_PREFIX}{socket.gethostname()}-{os.getpid()}-", dir=root)
    )
    keys = (
        "jax_compilation_cache_dir",
        "jax_persistent_cache_min_compile_time_secs",
        "jax_persistent_cache_min_entry_size_bytes",
        "jax_persistent_cache_enable_xla_caches",
    )
    before = {key: getattr(jax.config, key) for key in keys}
    try:
        for entry in shared.iterdir():
            if not entry.name.startswith("."):
                _link_or_copy(entry, own / entry.name)
        had = {entry.name for entry in own.iterdir()}
        jax.config.update("jax_compilation_cache_dir", str(own))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        # By default JAX also points XLA's GPU autotuning cache into the cache directory,
        # and that path enters every entry's key: with a directory per job no key would
        # ever repeat. It is a GPU cache; CPU programs lose nothing without it.
        jax.config.update("jax_persistent_cache_enable_xla_caches", "none")
        yield shared
        for entry in sorted(own.iterdir()):
            if entry.name in had or entry.name.startswith(".") or (shared / entry.name).exists():
                continue
            try:
                _publish(entry, shared)
            except OSError as exc:  # e.g. a full disk: the job's outputs are written already
                log.warning("compile cache: %s not kept: %s", entry.name, exc)
    finally:
        shutil.rmtree(own, ignore_errors=True)
        for key, value in before.items():
            jax.config.update(key, value)


__all__ = ["compile_cache", "machine_key"]
