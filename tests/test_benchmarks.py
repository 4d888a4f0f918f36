"""The benchmarks whose comparisons rest on a claim of their own: checked at small sizes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from paperrepro.learning import fused_adam

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

import adam_floor  # noqa: E402
import train_step  # noqa: E402


def _benchmark(script: str, *args: str, timeout: int):
    """``benchmarks/{script}`` run with ``args`` in a child process, as a user runs it."""
    return subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / script), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(REPO / "src")},
        check=False,
    )


def _updated(update, model, steps: int = 30):
    """``update`` applied ``steps`` times (``adam_floor.update_scan``); the weights."""
    weights, state = update.init(model)
    scale = np.random.default_rng(3).normal(0, 1e-2, steps).astype("float32")
    # An offset, so that the biases (zero at first, so zero gradients c * w) move too.
    epoch = adam_floor.update_scan(update, gradient=lambda c, w: c * w + 1e-3)
    weights, _ = epoch(weights, state, scale)
    return [np.asarray(w) for w in weights]


def test_written_out_adam_is_keras_adam_bit_for_bit() -> None:
    """``adam_by_hand`` costs what Keras' Adam costs because it is Keras' arithmetic."""
    import keras

    from paperrepro.learning import stacked as st
    from paperrepro.learning.model import ADAM_DEFAULTS

    model = st.initial_stacked(range(2))
    ours = _updated(adam_floor.HandAdam(exact=True), model)
    theirs = _updated(
        adam_floor.KerasUpdate(keras.optimizers.Adam(learning_rate=0.001, **ADAM_DEFAULTS)),
        model,
    )
    start = [np.asarray(w) for w in model.get_weights()]
    assert all(not np.array_equal(a, b) for a, b in zip(ours, start, strict=True))
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_array_equal(a, b)
    # Without its square root and division it is another update (what the benchmark times).
    other = _updated(adam_floor.HandAdam(exact=False), model)
    assert any(not np.array_equal(a, b) for a, b in zip(other, theirs, strict=True))


def test_adam_floor_prints_its_parts_and_ratio() -> None:
    run = _benchmark("adam_floor.py", "--steps=40", "--epochs=1", timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    parts = ("trainer", "trainer_keras_update", "trainer_sgd", "adam_alone", "sgd_alone")
    parts += ("adam_no_sqrt_div", "adam_by_hand", "sqrt_div_alone")
    assert all(result[f"us_{p}"] > 0 for p in parts)
    floor = result["us_trainer_sgd"] - result["us_sgd_alone"] + result["us_adam_alone"]
    assert abs(result["floor_us"] - floor) < 2e-3
    assert abs(result["ratio"] - result["us_trainer"] / result["floor_us"]) < 2e-3
    over = result["us_trainer"] / result["us_sqrt_div_alone"]
    assert abs(result["over_divider"] - over) < 2e-3


def test_adam_floor_refuses_an_empty_run() -> None:
    run = _benchmark("adam_floor.py", "--steps=0", timeout=120)
    assert run.returncode != 0
    assert "--steps=0" in run.stderr and "expected both >= 1" in run.stderr


def test_train_step_times_two_workflow_jobs() -> None:
    """The benchmark's jobs run the training script's path (folds file, compile cache)."""
    run = _benchmark(
        "train_step.py",
        "--members=4",
        "--steps=40",
        "--epochs=1",
        "--job-epochs=2",
        "--rounds=2",
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert (result["jobs"], result["job_epochs"]) == (2, 2)
    # The group and the baseline each the median of their alternating rounds.
    assert len(result["rounds"]) == 2
    for key in ("us_per_member_step", "baseline_us_per_step"):
        median = float(np.median([r[key] for r in result["rounds"]]))
        assert abs(result[key] - median) < 1e-3 * median + 0.01
    if result["fused_adam"]:  # the same group with Keras' own update, timed beside it
        assert result["keras_update_us_per_member_step"] > 0
    else:
        assert result["keras_update_us_per_member_step"] is None
    assert result["jobs_member_steps_per_second"] > 0
    assert result["jobs_logged_member_steps_per_second"] > 0
    assert len(result["jobs_silent_rows"]) == 2
    assert all(0 <= f <= 1 for f in result["jobs_silent_rows"])
    ratio = result["baseline_us_per_step"] / result["us_per_member_step"]
    assert abs(result["ratio"] - ratio) < 1e-3 * ratio + 0.05
    # The paper profile at paperrepro cost's 12 x 960 x 1881 x 10000 member-steps, one thread.
    hours = 12 * 960 * 1881 * 10000 * result["us_per_member_step"] / 3.6e9
    assert abs(result["paper_cpu_hours"] - hours) < 1e-3 * hours


def test_train_step_refuses_no_rounds() -> None:
    run = _benchmark("train_step.py", "--rounds=0", timeout=300)
    assert run.returncode != 0
    assert "--rounds=0: expected at least 1" in run.stderr


@pytest.mark.skipif(not fused_adam.available(), reason=f"fused Adam: {fused_adam.status()}")
def test_kernel_ab_tells_the_same_bits_from_others(tmp_path: Path, moved_kernel: Path) -> None:
    """Two versions timed in turn; equal bits are told from a change that moves them (the
    first moment rounded twice instead of once: Keras' bits no more)."""
    kernel = REPO / "src" / "paperrepro" / "learning" / "mlp_epoch.cc"
    same = tmp_path / "same.cc"
    same.write_text(kernel.read_text() + "\n// a comment: another build, the same code\n")
    small = ("--rounds=2", "--epochs=1", "--steps=40")
    # A version against itself (by position, not by name), another build of it, another code.
    for other, want in (("worktree", True), (str(same), True), (str(moved_kernel), False)):
        run = _benchmark("kernel_ab.py", "worktree", other, *small, timeout=600)
        assert run.returncode == 0, run.stderr[-2000:]
        result = json.loads(run.stdout.strip().splitlines()[-1])
        assert result["same_bits"] is want
        assert len(result["ratios"]) == 2 and result["ratio"] > 0
    run = _benchmark("kernel_ab.py", "no-such-revision", *small, timeout=300)
    assert run.returncode != 0
    assert "'no-such-revision': expected 'worktree', a file or a git revision" in run.stderr


def test_silent_rows_counts_rows_of_zero_first_moments() -> None:
    # Two members' kernels of 2 x 8 and 3 x 8 (10 rows): a row counts only where all its
    # first moments are zero (-0 too), not where one is; the biases' moments do not count.
    m1, m2 = np.ones((2, 2, 8), "float32"), np.ones((2, 3, 8), "float32")
    m1[0, 1] = 0.0
    m2[1, :2] = -0.0
    m2[0, 0, :7] = 0.0  # one nonzero left
    state = {"m_W1": m1, "m_W2": m2, "m_b1": np.zeros((2, 8), "float32")}

    class Saved(dict):
        files = property(lambda self: list(self))

    assert train_step.silent_rows(Saved(state)) == 0.3


@pytest.mark.skipif(not fused_adam.available(), reason=f"fused Adam: {fused_adam.status()}")
def test_divider_times_the_fma_root_with_the_dividers_bits() -> None:
    """The square root on the FMA pipes equals vsqrtps both where its exact test accepts it
    and where it falls back (for every v below 2^-102, where s * ulp(s) is flushed to zero:
    the bit patterns of [2^-103, 2^-101) hold both), and every share of it leaves the
    catch-up's weights and moments as the divider's."""
    run = _benchmark(
        "divider.py", "--passes=3", "--weights=256", "--check-range=0c000000:0d000000", timeout=300
    )
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["check_patterns"] == 0x0D000000 - 0x0C000000
    assert result["check_mismatches"] == 0
    assert 0 < result["check_fallback_share"] < 1
    assert set(result["same_bits"]) == {f"fma_{q}_of_4" for q in range(1, 5)}
    assert all(result["same_bits"].values())
    # ... and the steps moved the state they agree on: every first and second moment decays,
    # and most weights move by at least an ulp.
    assert result["divider_changed"]["m"] == result["divider_changed"]["v"] == 1.0
    assert result["divider_changed"]["w"] > 0.5
    ns = result["ns_per_vector_step"]
    assert all(x > 0 for x in ns.values())
    for name, ratio in result["ratio"].items():
        assert abs(ratio - ns[name] / ns["divider"]) < 1e-3 * ratio + 1e-3
    assert result["ratio"]["divider"] == 1.0
    run = _benchmark("divider.py", "--weights=100", "--no-check", timeout=120)
    assert run.returncode != 0
    assert "--weights=100: expected steps and passes >= 1" in run.stderr


def test_planner_benchmark_counts_the_qps_a_plan_solves() -> None:
    """One walk, one plan per cycle: the default MIQP's 12 assignments, and more QPs in all
    than its enumeration solves (the bounds' relaxations and the measured state's follow-up)."""
    run = _benchmark("planner.py", "--walks=1", "--repeats=1", timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["candidates_median"] == 12
    assert 1 <= result["qps_solved_median"] <= 12
    assert result["qp_count_median"] > result["qps_solved_median"]
    ratio = result["baseline_ms_median"] / result["plan_ms_median"]
    assert abs(result["ratio"] - ratio) < 0.01 * ratio
    assert result["cycles"] >= 2 and result["physics_realtime_factor"] > 0
    run = _benchmark("planner.py", "--walks=0", timeout=120)
    assert run.returncode != 0
    assert "--walks=0 --repeats=5: expected 1 to 3 walks" in run.stderr
