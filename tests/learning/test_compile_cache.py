"""XLA's compiled programs shared between jobs: whole entries only, and no output changes.

JAX reads its cache directory once per process, so each job here is a process of its own,
as the workflow's jobs are.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

from paperrepro.learning.compile_cache import machine_key

REPO = Path(__file__).resolve().parents[2]

JOB = """
import json, sys
from paperrepro.learning.backend import configure, without_tensorflow
configure("jax", 1)
without_tensorflow()
import jax, jax.numpy as jnp
from paperrepro.learning.compile_cache import compile_cache

hits = []
jax.monitoring.register_event_listener(
    lambda event, **kw: hits.append(event) if event.endswith("/cache_hits") else None
)
root = None if sys.argv[1] == "none" else sys.argv[1]
with compile_cache(root):
    {work}
print(json.dumps({{"hits": len(hits), "out": out}}))
"""

SUM = "out = float(jax.jit(lambda x: jnp.sin(x) @ x.T)(jnp.ones((8, 8))).sum())"


def job(root, work: str = SUM, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """``work`` in a process of its own, inside ``compile_cache(root)``."""
    script = JOB.format(work=textwrap.indent(work, "    ").strip())
    path = os.pathsep.join([str(REPO / "src"), str(REPO / "tests" / "learning")])
    run = subprocess.run(
        [sys.executable, "-c", script, str(root) if root is not None else "none", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": path},
        check=False,
    )
    if check:
        assert run.returncode == 0, run.stderr[-3000:]
    return run


def report(run: subprocess.CompletedProcess) -> dict:
    return json.loads(run.stdout.splitlines()[-1])


def entries(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in (root / machine_key()).iterdir()}


def test_a_second_job_loads_what_the_first_compiled(tmp_path: Path) -> None:
    first = report(job(tmp_path))
    kept = entries(tmp_path)
    assert kept and first["hits"] == 0
    assert not any(name.startswith(".") for name in kept)  # no temporary left
    assert [p.name for p in tmp_path.iterdir()] == [machine_key()]  # no job directory left
    second = report(job(tmp_path))
    assert second["hits"] >= 1 and second["out"] == first["out"]
    assert entries(tmp_path) == kept  # nothing rewritten


def test_no_root_keeps_no_cache() -> None:
    work = SUM + "\nout = [out, jax.config.jax_compilation_cache_dir]"
    out = report(job(None, work))
    assert out["hits"] == 0 and out["out"][1] is None  # JAX's cache stays off


def test_a_job_that_raises_publishes_nothing(tmp_path: Path) -> None:
    run = job(tmp_path, SUM + "\nraise SystemExit('failed on purpose')", check=False)
    assert run.returncode != 0 and "failed on purpose" in run.stderr
    assert entries(tmp_path) == {}
    assert [p.name for p in tmp_path.iterdir()] == [machine_key()]


def test_a_killed_jobs_directory_is_removed_and_never_read(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".job-{socket.gethostname()}-{dead.pid}-abc"
    stale.mkdir()
    (stale / "jit_truncated-cache").write_bytes(b"\x28\xb5")  # as a kill mid-write leaves
    job(tmp_path)
    assert not stale.exists()
    assert entries(tmp_path) and "jit_truncated-cache" not in entries(tmp_path)


TRAIN = """
import hashlib, pathlib, dataclasses
import numpy as np
from test_trainer import small_config, small_dataset
from paperrepro.learning.trainer import train_joint
X, Y = small_dataset()
Y = Y[:, :, 0]
out_dir = pathlib.Path(sys.argv[2])
train_joint(X, Y, 0, dataclasses.replace(small_config(), epochs=(2,)), 2, None, out_dir, threads=1)
state = np.load(next(out_dir.rglob("state.npz")))
out = {name: hashlib.sha256(state[name].tobytes()).hexdigest() for name in state.files}
"""


def test_training_with_the_cache_gives_the_same_bits(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    plain = report(job(None, TRAIN, str(tmp_path / "plain")))
    cold = report(job(cache, TRAIN, str(tmp_path / "cold")))
    warm = report(job(cache, TRAIN, str(tmp_path / "warm")))
    assert cold["hits"] == 0 and warm["hits"] >= 5  # the scan, initialisers, evaluation
    assert plain["out"] == cold["out"] == warm["out"]
    assert len(warm["out"]) >= 10  # weights, moments, step, generator states


def test_an_entry_that_cannot_be_kept_is_logged_not_fatal(tmp_path: Path, monkeypatch, caplog):
    """A full disk when publishing: the job's work is done, so it is a warning."""
    import jax

    from paperrepro.learning import compile_cache as cc

    def full(entry, shared):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cc, "_publish", full)
    before = jax.config.jax_compilation_cache_dir
    with caplog.at_level("WARNING", logger=cc.__name__), cc.compile_cache(tmp_path) as shared:
        own = Path(jax.config.jax_compilation_cache_dir)
        (own / "jit_f-0123-cache").write_bytes(b"entry")  # as JAX writes one (no compiling here)
    assert shared == tmp_path / machine_key() and list(shared.iterdir()) == []
    assert "jit_f-0123-cache not kept" in caplog.text and "No space left" in caplog.text
    assert not own.exists() and jax.config.jax_compilation_cache_dir == before
