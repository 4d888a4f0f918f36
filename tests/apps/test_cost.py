"""``paperrepro cost`` / ``python -m paperrepro.cost``: job counts and training cost of a
profile, checked against the figures worked out by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from paperrepro.apps.cost import cost, job_member_steps, job_runtime_minutes
from paperrepro.config import compose

REPO = Path(__file__).resolve().parents[2]


def _figures(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])


def test_tiny_profile_by_hand(python_m) -> None:
    run = python_m("paperrepro.cost", "profile=tiny")
    assert run.returncode == 0, run.stderr
    figures = _figures(run.stdout)
    # 3 runs at 2508 cycles per 400: 18.81 -> 19 cycles; trimmed to 16 (4 folds of 4), so
    # 12 training samples per fold; 4 folds (n_repeats 1) x 12 x 4 epochs = 192 per joint.
    assert figures["cycles"] == 19
    assert figures["train_samples_per_fold"] == 12
    assert figures["folds_per_joint"] == 4
    assert figures["member_steps"] == 12 * 192 == 2304
    assert figures["core_hours"] == pytest.approx(2304 * 12.4e-6 / 3600)
    assert figures["training_jobs"] == 24  # 12 joints x milestones [2, 4], one chunk each
    assert (figures["chunks_per_joint"], figures["folds_per_job"]) == (1, 4)
    assert figures["gather_jobs"] == 24
    assert (figures["runs"], figures["run_jobs"]) == (3, 2)  # runs_per_job 2: slices of 2 and 1
    assert figures["walk_jobs"] == 5  # CM trials, PM trials at 2 milestones, 2 held-out sets
    assert figures["walks"] == 2 * 3 + 2 * 2  # 2 trials x (CM + 2 PM milestones), 2 pairs x 2
    assert "member-steps: 12 joints x 4 folds x 12 samples x 4 epochs = 2304\n" in run.stdout


def test_paper_profile_by_hand(paperrepro) -> None:
    run = paperrepro("cost", "profile=paper")
    assert run.returncode == 0, run.stderr
    figures = _figures(run.stdout)
    # 2508 cycles, 1881 training samples per fold, 960 folds, 10000 epochs, 12 joints.
    assert figures["member_steps"] == 12 * 960 * 1881 * 10000
    assert figures["core_hours"] == pytest.approx(216_691_200_000 * 12.4e-6 / 3600)
    # train.folds_per_job 16: 60 chunks of each joint's 960 folds, a job each per milestone
    assert figures["training_jobs"] == 12 * 7 * 60
    assert (figures["chunks_per_joint"], figures["folds_per_job"]) == (60, 16)
    assert figures["gather_jobs"] == 12 * 7
    assert (figures["runs"], figures["run_jobs"]) == (400, 40)
    assert figures["walk_jobs"] == 1 + 7 + 2 + 1  # CM, PM per milestone, held-out, SCIP
    assert figures["walks"] == 5 * 8 + 2 * 20 + 5
    assert "training: 5040 jobs (12 joints x 7 milestones x 60 chunks of at most 16 folds)" in (
        run.stdout
    )


def test_the_readme_example_is_the_commands_output(paperrepro) -> None:
    # The README's example of `python -m paperrepro.cost profile=paper`, line by line, is
    # what the command prints (its last line, the JSON, is left out of the example).
    readme = (REPO / "README.md").read_text()
    prompt = "$ python -m paperrepro.cost profile=paper\n"
    assert prompt in readme, "README.md has no example of the cost command"
    example = readme.split(prompt, 1)[1].split("```", 1)[0].strip("\n").splitlines()
    run = paperrepro("cost", "profile=paper")
    assert run.returncode == 0, run.stderr
    assert example == run.stdout.strip().splitlines()[:-1]


def test_slurm_runtime_limits_by_hand() -> None:
    # The paper profile's chunks of 16 folds, 2500 epochs from milestone to milestone, 1881
    # samples each: 75,240,000 member-steps at 2 x 12.4 us = 31.1 min -> 32, plus 10.
    paper = compose(profile="paper")
    assert job_runtime_minutes(paper, 5000, 16) == 42
    assert job_runtime_minutes(paper, 100, 16) == 10 + 2  # 100 epochs: 1.24 min -> 2
    # paper1's jobs are a joint's 4 folds: 2500 epochs 7.8 min -> 8, plus 10.
    paper1 = compose(profile="paper1")
    assert job_runtime_minutes(paper1, 10000, 4) == 18
    # A retried job gets twice (three times, ...) its first limit.
    assert job_runtime_minutes(paper1, 10000, 4, attempt=2) == 36
    assert job_runtime_minutes(paper1, 10000, 4, attempt=3) == 54
    with pytest.raises(ValueError, match="attempt=0"):
        job_runtime_minutes(paper1, 10000, 4, attempt=0)


def test_given_cycles_and_rate(python_m) -> None:
    # The tiny run's real dataset has 7 cycles: 4 used, 3 train each fold.
    run = python_m("paperrepro.cost", "profile=tiny", "cycles=7", "--us-per-member-step", "34")
    assert run.returncode == 0, run.stderr
    figures = _figures(run.stdout)
    assert figures["member_steps"] == 12 * 4 * 3 * 4
    assert figures["core_hours"] == pytest.approx(576 * 34e-6 / 3600)
    flag = python_m("paperrepro.cost", "profile=tiny", "cycles=7", "--us-per-member-step=34")
    assert _figures(flag.stdout) == figures


@pytest.mark.parametrize(
    ("arg", "key"),
    [("us_per_member_step=0", "us_per_member_step=0"), ("cycles=3", "cycles=3")],
)
def test_bad_input_is_one_line(python_m, arg: str, key: str) -> None:
    run = python_m("paperrepro.cost", "profile=tiny", arg)
    assert run.returncode == 2
    assert run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"paperrepro.cost: {key}"), run.stderr


def test_each_training_job_trains_from_the_milestone_before() -> None:
    cfg = compose(profile="tiny")
    assert job_member_steps(cfg, 19, 2) == 4 * 12 * 2
    assert job_member_steps(cfg, 19, 4) == 4 * 12 * (4 - 2)
    # The jobs add up to the whole training.
    total = sum(job_member_steps(cfg, 19, e) for e in cfg.train.epochs)
    assert 12 * total == cost(cfg, 19, 17.0)["member_steps"]


def test_the_estimate_names_a_published_datasets_count(python_m) -> None:
    # docs/results/paper1 holds the paper1 run's dataset summary, made with paper1's config.
    summary = REPO / "docs" / "results" / "paper1" / "dataset" / "summary.json"
    kept = json.loads(summary.read_text())["cycles_kept"]
    hint = f"has {kept}: cycles={kept}"
    run = python_m("paperrepro.cost", "profile=paper1")
    assert run.returncode == 0, run.stderr
    assert _figures(run.stdout)["cycles"] == 2508  # the estimate stays the paper's rate
    assert (
        "2508 cycles (the paper's 2508 per 400 runs); "
        f"docs/results/paper1/dataset/summary.json {hint}"
    ) in run.stdout
    given = python_m("paperrepro.cost", "profile=paper1", f"cycles={kept}")
    assert _figures(given.stdout)["cycles"] == kept and f"has {kept}" not in given.stdout
    # Another dataset than the published one's: no hint from it.
    fewer = python_m("paperrepro.cost", "profile=paper1", "datagen.runs=50")
    assert fewer.returncode == 0, fewer.stderr
    assert f"has {kept}" not in fewer.stdout
    other_robot = python_m("paperrepro.cost", "profile=paper1", "robot.mounting=printed")
    assert f"has {kept}" not in other_robot.stdout
    longer = python_m("paperrepro.cost", "profile=paper1", "datagen.max_distance=1.25")
    assert f"has {kept}" not in longer.stdout
    # A training override leaves the dataset as it was: the hint stays.
    epochs = python_m("paperrepro.cost", "profile=paper1", "train.epochs=[100,500]")
    assert hint in epochs.stdout
