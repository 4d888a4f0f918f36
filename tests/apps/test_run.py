"""``paperrepro run``: the overrides are checked, then the real Snakemake runs (dry here)."""

from __future__ import annotations

from pathlib import Path


def test_a_bad_override_stops_with_one_line(paperrepro) -> None:
    bad = paperrepro("run", "train.nope=1", timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "paperrepro run: unknown key 'train.nope' in override 'train.nope=1'; "
        "'train' accepts: backend, epochs, batch_size, learning_rate, n_splits, n_repeats, "
        "random_state, seed, final_model, folds_per_job, checkpoint_minutes, compile_cache"
    ]


def test_checks_then_runs_snakemake_with_the_arguments_after_the_dashes(
    paperrepro, tmp_path: Path
) -> None:
    dry = paperrepro(
        "run", "profile=tiny", "datagen.runs=2", "--", "-n", "-d", str(tmp_path), "all"
    )
    assert dry.returncode == 0, dry.stderr
    assert "results/tiny/runs/1.npz" in dry.stdout and "results/tiny/runs/2.npz" not in dry.stdout
    command = dry.stderr.splitlines()[0]
    assert command.startswith("paperrepro run: ") and command.endswith(
        f" -n -d {tmp_path} all --config profile=tiny overrides=datagen.runs=2"
    )
    assert paperrepro("run", "-h").stdout.startswith("Run the workflow: ``paperrepro run")
