"""The Snakemake workflow through the real `snakemake` command line."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from paperrepro.config import compose, to_dict


@pytest.fixture
def snakemake(snakemake_cli):
    return snakemake_cli


def test_dry_run_lists_the_robot_rule(snakemake, tmp_path: Path) -> None:
    run = snakemake(tmp_path, "-n", "all")
    assert run.returncode == 0, run.stderr
    out = run.stdout + run.stderr
    assert "rule robot:" in out and "results/default/robot/robot.urdf" in out
    assert not (tmp_path / "results").exists()


def test_dry_run_of_the_paper_profile(snakemake, tmp_path: Path) -> None:
    run = snakemake(tmp_path, "-n", "all", "--config", "profile=paper")
    assert run.returncode == 0, run.stderr
    assert "results/paper/robot/robot.urdf" in run.stdout + run.stderr


@pytest.mark.parametrize(
    ("config", "expected"),
    [
        (
            ["overrides=train.nosuch=3"],
            "unknown key 'train.nosuch' in override 'train.nosuch=3'; 'train' accepts: ",
        ),
        (["overrides=datagen.runs=many"], "datagen.runs='many': expected an integer in [1, "),
        (
            ["overrides=planner.qp.zmp_margin=0.5"],
            "planner.qp.zmp_margin=0.5: expected a number in [0, 0.2]",
        ),
        (
            ["profile=nope"],
            "unknown profile 'nope' in override 'profile=nope'; available: default, paper",
        ),
    ],
)
def test_bad_config_stops_before_any_job_with_one_line(
    snakemake, tmp_path, config, expected
) -> None:
    run = snakemake(tmp_path, "-c1", "all", "--config", *config)
    assert run.returncode != 0
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert lines == [f"paperrepro: config error: {lines[0].split('config error: ', 1)[1]}"]
    assert expected in lines[0]
    assert not (tmp_path / "results").exists()


def test_run_writes_resolved_config_and_urdf(snakemake, tmp_path: Path, bullet) -> None:
    overrides = "overrides=robot.mounting=printed datagen.runs=7 train.epochs=[3,9]"
    targets = ["results/default/config.yaml", "results/default/robot/robot.urdf"]
    run = snakemake(tmp_path, "-c1", "--config", overrides, "--", *targets)
    assert run.returncode == 0, run.stderr
    out = tmp_path / "results" / "default"
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    expected = compose(["robot.mounting=printed", "datagen.runs=7", "train.epochs=[3,9]"])
    assert resolved == to_dict(expected)
    pb, client = bullet
    body = pb.loadURDF(str(out / "robot" / "robot.urdf"), physicsClientId=client)
    assert pb.getNumJoints(body, physicsClientId=client) == 16
    # Nothing is left to do: the outputs are complete and up to date.
    again = snakemake(tmp_path, "-n", "--config", overrides, "--", *targets)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr


def test_tiny_profile_makes_the_dataset_and_figure_3(snakemake, tmp_path: Path) -> None:
    run = snakemake(
        tmp_path, "-c2", "--config", "profile=tiny", "--",
        "results/tiny/dataset/cycles.npz", "results/tiny/figures/fig3.png",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    out = tmp_path / "results" / "tiny"
    import json

    import numpy as np

    with np.load(out / "dataset" / "cycles.npz") as data:
        x, y = data["X"], data["Y"]
    summary = json.loads((out / "dataset" / "summary.json").read_text())
    assert x.shape == (summary["cycles_kept"], 4) and y.shape == (len(x), 240, 12)
    assert summary["runs"] == 3 and summary["runs_by_status"] == {"reached": 3}
    assert (out / "figures" / "fig3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for r in range(3):
        assert (out / "benchmarks" / "runs" / f"{r}.tsv").is_file()
        assert "reached" in (out / "logs" / "runs" / f"{r}.log").read_text()


def test_paperrepro_command_checks_overrides_then_runs_snakemake(tmp_path: Path) -> None:
    command = shutil.which("paperrepro", path=str(Path(sys.executable).parent)) or "paperrepro"
    bad = subprocess.run([command, "train.nope=1"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "paperrepro: config error: unknown key 'train.nope' in override 'train.nope=1'; "
        "'train' accepts: backend, epochs, batch_size, learning_rate, n_splits, n_repeats, "
        "random_state, seed"
    ]
    dry = subprocess.run(
        [command, "profile=tiny", "datagen.runs=2", "--", "-n", "-d", str(tmp_path), "all"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert dry.returncode == 0, dry.stderr
    assert "results/tiny/runs/1.npz" in dry.stdout and "results/tiny/runs/2.npz" not in dry.stdout


def test_tiny_profile_trains_one_joint_through_both_milestones(snakemake, tmp_path: Path) -> None:
    import json

    import keras  # the models are plain Keras files

    target = "results/tiny/models/joint4/epochs4/metrics.json"
    run = snakemake(tmp_path, "-c2", "--config", "profile=tiny", "--", target)
    assert run.returncode == 0, run.stderr
    out = tmp_path / "results" / "tiny" / "models" / "joint4"
    metrics = json.loads((out / "epochs4" / "metrics.json").read_text())
    assert metrics["epochs"] == 4 and len(metrics["folds"]) == 4
    assert (out / "epochs2" / "state.npz").is_file()  # 4 resumed from 2
    model = keras.saving.load_model(out / "epochs4" / "fold0.keras")
    assert model.count_params() == 12656
    log = (tmp_path / "results" / "tiny" / "logs" / "train" / "joint4_epochs4.log").read_text()
    assert "epoch 4/4 train loss" in log
