"""The workflow on a real SLURM scheduler: a single-node cluster started for the test
(tools/slurm_cluster.sh: munge, slurmctld, slurmd), the tiny profile run through the SLURM
executor plugin with profiles/slurm from a clean copy of the repository, and its outputs
compared with a local run of the same profile (tools/compare_results.py: clocks aside).

Skipped, with the reason, where SLURM cannot be started here (not Linux, not root, no
apt-get to install it, another SLURM already listening) or the plugin is not installed. Bounded:
every command runs under ``timeout -k``, and the test fails rather than wait past
:data:`BUDGET_S`.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from paperrepro.config import compose
from paperrepro.experiments.datagen import run_chunks
from paperrepro.jobs import fold_chunks

pytestmark = [pytest.mark.cluster, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
CLUSTER_SCRIPT = REPO / "tools" / "slurm_cluster.sh"
PROFILE = REPO / "profiles" / "slurm"
# s: the cluster's start, the SLURM run and the comparison. About 8 min on a quiet machine of
# this kind; on a slower one, with the other test worker busy beside it, more than 10.
BUDGET_S = 1200
START_S = 180  # s: installing SLURM (apt-get) took 16-25 s, starting it 2 s
COMPARE_S = 60

# The tiny profile's jobs take seconds and each SLURM job costs about 10 s to start: here more
# of them share SLURM jobs than under the profile's groups alone. A group job runs its jobs one
# after another: the set-up, three runs, the dataset and the folds in one, the twelve joints'
# training in two, one per CPU of the node.
TINY = compose(profile="tiny")
TEST_GROUPS = {
    "resolved_config": "prepare",
    "robot": "prepare",
    **{
        f"generate_runs_{c.start}_{c.stop - 1}": "prepare"
        for c in run_chunks(TINY.datagen.runs, TINY.datagen.runs_per_job)
    },
    "clean_dataset": "prepare",
    "fig3": "prepare",
    "folds": "prepare",
    **{
        f"train_joint_{c.start}_{c.stop - 1}": "train"
        for c in fold_chunks(TINY.train.n_splits * TINY.train.n_repeats, TINY.train.folds_per_job)
    },
}
TEST_GROUP_COMPONENTS = {"prepare": 2, "train": 6}


def _bounded(command: list[str], seconds: float, **kwargs) -> subprocess.CompletedProcess:
    """``command`` under ``timeout -k 10``: SIGTERM, then SIGKILL (Snakemake waiting on SLURM
    ignores SIGTERM), with Python's own timeout behind it."""
    seconds = max(int(seconds), 1)
    return subprocess.run(
        ["timeout", "-k", "10", str(seconds), *command],
        capture_output=True,
        text=True,
        timeout=seconds + 30,
        **kwargs,
    )


def _why_not() -> str | None:
    """Why SLURM cannot run here, or None."""
    if not sys.platform.startswith("linux"):
        return f"a SLURM cluster needs Linux, not {sys.platform}"
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return "snakemake-executor-plugin-slurm is not installed (pip install -r requirements.txt)"
    if shutil.which("timeout") is None:
        return "coreutils' timeout is missing"
    if os.geteuid() != 0:
        return "installing and starting munge and the SLURM daemons needs root"
    return None


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A running single-node SLURM: (its directory, when its start began, monotonic s);
    stopped afterwards by its PIDs."""
    reason = _why_not()
    if reason:
        pytest.skip(reason)
    started = time.monotonic()
    directory = tmp_path_factory.mktemp("slurm")
    start = _bounded(["bash", str(CLUSTER_SCRIPT), "start", str(directory)], START_S)
    if start.returncode != 0:
        lines = (start.stderr or start.stdout or "no output").strip().splitlines()
        pytest.skip(f"SLURM could not be started here: {lines[-1]}")
    try:
        yield directory, started
    finally:
        # Jobs of a run that was killed would outlive it: cancel them before the daemons go.
        env = {**os.environ, "SLURM_CONF": str(directory / "slurm.conf")}
        _bounded(["scancel", "--full", "--partition=local"], 30, env=env)
        stop = _bounded(["bash", str(CLUSTER_SCRIPT), "stop", str(directory)], 60)
        assert stop.returncode == 0, stop.stderr


def _group_args() -> list[str]:
    """The profile's groups changed by :data:`TEST_GROUPS` (the command line replaces the
    profile's lists, so all are given)."""
    profile = yaml.safe_load((PROFILE / "config.yaml").read_text())
    groups = dict(item.split("=") for item in profile["groups"]) | TEST_GROUPS
    components = dict(item.split("=") for item in profile["group-components"])
    components = {k: v for k, v in components.items() if k in groups.values()}
    components |= {k: str(v) for k, v in TEST_GROUP_COMPONENTS.items()}
    return [
        "--groups",
        *(f"{rule}={group}" for rule, group in groups.items()),
        "--group-components",
        *(f"{group}={n}" for group, n in components.items()),
    ]


def test_tiny_profile_on_slurm_matches_the_local_run(
    tiny_checkout: Path, cluster: tuple[Path, float], tmp_path: Path, checkout_copier
) -> None:
    # tiny_checkout (the local run) is session-scoped, so it is made before the cluster starts.
    local = tiny_checkout / "results" / "tiny"
    directory, started = cluster

    checkout = checkout_copier(tmp_path / "checkout")
    shutil.copytree(PROFILE, checkout / "profiles" / "slurm")
    env = {
        **os.environ,
        "SLURM_CONF": str(directory / "slurm.conf"),
        # The checkout's package first, as in the local run; the rest for the plugin.
        "PYTHONPATH": os.pathsep.join(
            p for p in (str(checkout / "src"), os.environ.get("PYTHONPATH")) if p
        ),
    }
    snakemake = shutil.which("snakemake", path=str(Path(sys.executable).parent)) or "snakemake"
    command = [
        snakemake,
        "-s",
        str(checkout / "Snakefile"),
        "-d",
        str(checkout),
        "--workflow-profile",
        str(checkout / "profiles" / "slurm"),
        "all",
        "--config",
        "profile=tiny",
        *_group_args(),
    ]
    left = BUDGET_S - COMPARE_S - (time.monotonic() - started)
    run = _bounded(command, left, cwd=checkout, env=env)
    log = run.stdout + run.stderr
    assert run.returncode == 0, f"exit {run.returncode} (124/137: timed out):\n{log[-4000:]}"
    assert "submitted with SLURM jobid" in log  # the jobs went through the scheduler

    slurm = checkout / "results" / "tiny"
    compare = _bounded(
        [sys.executable, str(REPO / "tools" / "compare_results.py"), str(local), str(slurm)],
        COMPARE_S,
    )
    assert compare.returncode == 0, compare.stdout[-4000:] + compare.stderr[-2000:]
    elapsed = time.monotonic() - started
    assert elapsed < BUDGET_S, f"{elapsed:.0f} s: over the {BUDGET_S} s budget"
