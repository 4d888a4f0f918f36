"""The command lines, run as a user runs them: a real process, stdout and stderr apart."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

Run = Callable[..., subprocess.CompletedProcess]


def _run(command: list[str], cwd: Path | None, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=cwd)


@pytest.fixture(scope="session")
def paperrepro() -> Run:
    """``paperrepro ARGS ...``: the installed console script."""
    script = shutil.which("paperrepro", path=str(Path(sys.executable).parent)) or "paperrepro"
    return lambda *args, cwd=None, timeout=120: _run([script, *args], cwd, timeout)


@pytest.fixture(scope="session")
def python_m() -> Run:
    """``python -m MODULE ARGS ...`` with this interpreter."""
    return lambda *args, cwd=None, timeout=120: _run([sys.executable, "-m", *args], cwd, timeout)
