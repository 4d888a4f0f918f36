"""File IO at the pipeline's edges: damaged archives, format tags and read-only outputs are
one-line errors naming the file or directory; atomic writes keep the user's umask and leave
nothing half-written."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import paperrepro
from paperrepro.io import (
    NotWritableError,
    atomic_path,
    atomic_write,
    load_npz,
    save_npz,
    write_text,
)


class RecordError(ValueError):
    pass


@pytest.fixture
def good(tmp_path: Path) -> Path:
    path = tmp_path / "good.npz"
    save_npz(path, format=np.array("test/1"), x=np.arange(2000.0), text=np.array("hello"))
    return path


def damaged_files(good: Path) -> dict[str, Path]:
    """A new user's damaged ``.npz`` files beside ``good``: name -> path."""
    folder = good.parent
    data = good.read_bytes()
    flipped = bytearray(data)
    for i in (200, 300):  # inside the first member's compressed data
        flipped[i] ^= 0xFF
    files = {
        "truncated": data[: len(data) // 2],
        "text": b"not a zip file\n",
        "empty": b"",
        "flipped": bytes(flipped),
    }
    out = {}
    for name, content in files.items():
        out[name] = folder / f"{name}.npz"
        out[name].write_bytes(content)
    np.save(folder / "array.npy", np.arange(3))
    out["npy"] = (folder / "array.npy").rename(folder / "npy.npz")
    np.savez(folder / "objects.npz", o=np.array([{}], dtype=object))
    out["objects"] = folder / "objects.npz"
    out["directory"] = folder / "directory.npz"
    out["directory"].mkdir()
    return out


def test_the_good_file_reads_back(good: Path) -> None:
    raw = load_npz(good, RecordError, "test record", tag="test/1")
    assert list(raw) == ["format", "x", "text"] and str(raw["text"]) == "hello"
    np.testing.assert_array_equal(raw["x"], np.arange(2000.0))


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("truncated", "damaged or truncated archive"),
        ("text", "expected a .npz (zip) archive, found other data"),
        ("empty", "expected a .npz (zip) archive, found an empty file"),
        ("flipped", "array 'x' is damaged"),
        ("npy", "expected a .npz (zip) archive, found a single .npy array"),
        ("objects", "array 'o' holds Python objects, which are never unpickled"),
        ("directory", "Is a directory"),
    ],
)
def test_a_damaged_file_is_one_line_naming_it(good: Path, name: str, expected: str) -> None:
    path = damaged_files(good)[name]
    with pytest.raises(RecordError) as info:
        load_npz(path, RecordError, "test record")
    message = str(info.value)
    assert message.startswith(f"{path}: not a readable test record: ")
    assert expected in message and "\n" not in message
    # numpy's own hint would tell a new user to unpickle an untrusted file
    assert "allow_pickle" not in message and "unsafely" not in message


def test_a_missing_file_names_the_hint(tmp_path: Path) -> None:
    with pytest.raises(RecordError, match=r"none.npz: no such test record \(run the rule\)$"):
        load_npz(tmp_path / "none.npz", RecordError, "test record", " (run the rule)")


def test_the_format_tag_is_checked_by_value_and_type(good: Path, tmp_path: Path) -> None:
    with pytest.raises(
        RecordError, match=r"good.npz: not a test record: format='test/1': expected"
    ):
        load_npz(good, RecordError, "test record", tag="other/1")
    ints = tmp_path / "ints.npz"
    save_npz(ints, format=np.array(1))
    assert load_npz(ints, RecordError, "run", tag=1)["format"] == 1
    with pytest.raises(RecordError, match=r"not a run: format=1: expected '1'$"):
        load_npz(ints, RecordError, "run", tag="1")
    bare = tmp_path / "bare.npz"
    save_npz(bare, x=np.zeros(1))
    with pytest.raises(RecordError, match=r"not a run: format=None: expected 1$"):
        load_npz(bare, RecordError, "run", tag=1)


def write_both(npz: Path, text: Path) -> list[str | None]:
    """Try ``save_npz`` to ``npz`` and ``write_text`` to ``text``: each one's refusal, or None."""
    out: list[str | None] = []
    writes = ((lambda p: save_npz(p, x=np.zeros(1)), npz), (lambda p: write_text(p, "x"), text))
    for write, path in writes:
        try:
            write(path)
            out.append(None)
        except NotWritableError as exc:
            out.append(str(exc))
    return out


AS_NOBODY = """
import json, os, sys
from pathlib import Path
import numpy as np  # before the rights go: nobody may not read root's interpreter tree
from test_io import write_both
os.setgid(65534)
os.setuid(65534)
print(json.dumps(write_both(Path(sys.argv[1]), Path(sys.argv[2]))))
"""


def write_as_nobody(npz: Path, text: Path) -> list[str | None]:
    """:func:`write_both` in a child process that drops root's rights before it writes (root
    writes anywhere, whatever the mode)."""
    here = Path(__file__).parent
    src = Path(paperrepro.__file__).parents[1]
    run = subprocess.run(
        [sys.executable, "-c", AS_NOBODY, str(npz), str(text)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(src), str(here)])},
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout)


def test_a_read_only_output_directory_is_one_line_naming_it() -> None:
    root = os.geteuid() == 0
    folder = Path(tempfile.mkdtemp(prefix="paperrepro-ro-"))  # nobody must reach it, as root
    results = folder / "results"
    try:
        results.mkdir()
        folder.chmod(0o755)
        results.chmod(0o755 if root else 0o555)  # root's own folder is read-only to nobody
        target = results / "runs" / "0.npz"  # runs/ does not exist yet
        beside = results / "summary.json"
        npz, text = (write_as_nobody if root else write_both)(target, beside)
        assert npz == (
            f"{results}: not writable (Permission denied): expected a directory this user may "
            f"write 0.npz into"
        )
        assert text is not None and text.startswith(f"{results}: not writable (Permission ")
        assert text.endswith("write summary.json into")
        assert not list(results.iterdir())  # no temporary file left behind
    finally:
        results.chmod(0o755)
        shutil.rmtree(folder)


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
    with atomic_path(tmp_path / "d.keras") as path:
        path.write_bytes(b"\x00")
    for name in ("a.txt", "b.npz", "c.bin", "d.keras"):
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
