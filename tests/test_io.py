"""paperrepro.io: atomic writes keep the user's umask and leave nothing half-written."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from paperrepro.io import atomic_write, save_npz, write_text


@pytest.fixture
def umask():
    """Set the process umask for one test, and restore the previous one afterwards."""
    previous = os.umask(0o022)
    yield os.umask
    os.umask(previous)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize(("mask", "expected"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_get_the_mode_of_the_umask(tmp_path, umask, mask, expected) -> None:
    umask(mask)
    write_text(tmp_path / "a.txt", "text\n")
    save_npz(tmp_path / "b.npz", x=np.arange(3))
    with atomic_write(tmp_path / "c.bin", "wb") as handle:
        handle.write(b"\x00")
    for name in ("a.txt", "b.npz", "c.bin"):
        assert mode(tmp_path / name) == expected, name


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path, umask) -> None:
    umask(0o022)
    target = tmp_path / "out.txt"
    write_text(target, "old\n")
    with pytest.raises(RuntimeError, match="interrupted"), atomic_write(target) as handle:
        handle.write("new, half-written")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old\n" and mode(target) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
