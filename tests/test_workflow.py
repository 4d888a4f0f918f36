"""The Snakemake workflow through the real `snakemake` command line."""

from __future__ import annotations

import os
import re
import shutil
import stat
from pathlib import Path

import pytest
import yaml

from paperrepro.apps.cost import job_runtime_minutes
from paperrepro.config import compose, to_dict
from paperrepro.experiments.datagen import TIMING_FIELDS, RunRecord
from paperrepro.kernels import pin
from paperrepro.robot.model import N_JOINTS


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
    # Every training job's runtime limit (SLURM's) is job_runtime_minutes of its chunk.
    cfg = compose(profile="paper")
    jobs = re.findall(
        r"^    output: .*?/folds(\d+)-(\d+)/metrics\.json\n(?:    .*\n)*?"
        r"    wildcards: joint=\d+, epochs=(\d+)\n(?:    .*\n)*?    resources: .*?runtime=(\d+)",
        run.stdout,
        re.MULTILINE,
    )
    assert len(jobs) == N_JOINTS * len(cfg.train.epochs) * 60  # chunks of 16 of 960 folds
    limits = {}
    for first, last, epochs, runtime in jobs:
        folds = int(last) - int(first) + 1
        assert int(runtime) == job_runtime_minutes(cfg, int(epochs), folds), (epochs, folds)
        limits[int(epochs), folds] = int(runtime)
    assert limits[5000, 16] == 42 and limits[100, 16] == 12


def test_training_jobs_go_first_by_the_epochs_left_in_their_joint(
    snakemake, tmp_path: Path
) -> None:
    """Priority = the epochs a joint's chain has still to train, so that every joint moves
    through its milestones together and none is left to train alone at the end."""
    run = snakemake(tmp_path, "-n", "all", "--config", "overrides=train.final_model=true")
    assert run.returncode == 0, run.stderr
    epochs = list(compose().train.epochs)
    jobs = re.findall(
        r"^rule (train_\w+):\n(?:    .*\n)*?    wildcards: joint=\d+, epochs=(\d+)\n"
        r"(?:    priority: (\d+)\n)?",
        run.stdout,
        re.MULTILINE,
    )
    assert {rule for rule, _, _ in jobs} == {"train_joint_0_3", "train_final"}
    assert len(jobs) == 2 * N_JOINTS * len(epochs)
    for _, milestone, priority in jobs:
        k = epochs.index(int(milestone))
        assert int(priority or 0) == epochs[-1] - (epochs[k - 1] if k else 0)


@pytest.mark.parametrize(
    ("config", "expected"),
    [
        (
            ["overrides=train.nosuch=3"],
            "unknown key 'train.nosuch' in override 'train.nosuch=3'; 'train' accepts: ",
        ),
        (["overrides=datagen.runs=many"], "datagen.runs='many': expected an integer in [1, "),
        (
            ["overrides=datagen.runs_per_job=0"],
            "datagen.runs_per_job=0: expected an integer in [1, 100000]",
        ),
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


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        (
            "sim.physics_hz=100",
            "sim.physics_hz=100: expected a whole multiple of planner.gait.control_rate_hz=60",
        ),
        ("train.batch_size=2", "train.batch_size=2: expected 1, the only batch size the trainer"),
        ("planner.gait.stride_max=0", "planner.gait.stride_max=0: expected a number in (0, 0.5]"),
        (
            "planner.gait.samples_per_iteration=50",
            "unknown key 'planner.gait.samples_per_iteration' in override "
            "'planner.gait.samples_per_iteration=50'; 'planner.gait' accepts: control_rate_hz, ",
        ),
    ],
)
def test_bad_cross_field_override_stops_the_dry_run_before_any_job(
    snakemake, tmp_path, override, expected
) -> None:
    """Values accepted before and failing in a job (or in the data) stop ``snakemake -n``."""
    run = snakemake(tmp_path, "-n", "-q", "all", "--config", f"overrides={override}")
    assert run.returncode != 0
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("paperrepro: config error: "), run.stderr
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


def test_tiny_profile_makes_the_dataset_and_figure_3(tiny_results: Path) -> None:
    import json

    import numpy as np

    out = tiny_results
    with np.load(out / "dataset" / "cycles.npz") as data:
        x, y = data["X"], data["Y"]
    summary = json.loads((out / "dataset" / "summary.json").read_text())
    assert x.shape == (summary["cycles_kept"], 4) and y.shape == (len(x), 240, 12)
    assert summary["runs"] == 3 and summary["runs_by_status"] == {"reached": 3}
    assert (out / "figures" / "fig3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for span, runs in (("0-1", (0, 1)), ("2-2", (2,))):  # runs_per_job 2: two slices
        assert (out / "benchmarks" / "runs" / f"{span}.tsv").is_file()
        log = (out / "logs" / "runs" / f"{span}.log").read_text()
        assert all(f"run {r}: reached" in log for r in runs), log
        if pin(environ={}, modules={}):  # this CPU has AVX2 and FMA: the jobs ran pinned
            assert "'openblas': 'Haswell', 'piqp': 'piqp_python_avx2'}" in log, log


def test_tiny_profile_trains_every_joint_through_both_milestones(tiny_results: Path) -> None:
    import json

    import keras  # the models are plain Keras files

    for joint in range(12):
        out = tiny_results / "models" / f"joint{joint}"
        metrics = json.loads((out / "epochs4" / "metrics.json").read_text())
        assert metrics["epochs"] == 4 and metrics["epochs_resumed_from"] == 2
        assert len(metrics["folds"]) == 4
    model = keras.saving.load_model(out / "epochs4" / "fold0.keras")
    assert model.count_params() == 12656
    log = (tiny_results / "logs" / "train" / "joint4_epochs4_folds0-3.log").read_text()
    assert "epoch 4/4 train loss" in log


def test_tiny_profile_writes_the_tables_figures_and_report(tiny_results: Path) -> None:
    import re

    import pandas as pd

    from paperrepro import paper
    from paperrepro.sim.records import WalkRecord

    out = tiny_results
    table5 = pd.read_csv(out / "tables" / "table5.csv")
    assert list(table5["method"]) == ["cm"] * 3 + ["pm"] * 3  # 2 trials and their mean
    assert list(table5["trial"].astype(str)) == ["1", "2", "mean"] * 2
    cm = table5[(table5["method"] == "cm") & (table5["trial"] != "mean")]
    assert set(cm["status"]) == {"reached"}
    mean = table5[(table5["method"] == "cm") & (table5["trial"] == "mean")].iloc[0]
    assert mean["D_cm"] == pytest.approx(cm["D_cm"].mean(), abs=1e-3)
    assert mean["paper_D_cm"] == pytest.approx(paper.TABLE5_MEAN_D_CM["cm"])
    walk = WalkRecord.from_npz(out / "walks" / "cm" / "trial1.npz")
    assert cm.iloc[0]["D_cm"] == pytest.approx(100 * walk.summary.D_m, abs=1e-3)
    table6 = pd.read_csv(out / "tables" / "table6.csv")
    assert len(table6) == 3 and table6["pitch_max"].notna().all()
    for name in ("table5.md", "table6.md"):
        assert re.search(r"\n\|\s*trial\s*\|", (out / "tables" / name).read_text())
    for fig in ("fig6", "fig7", "fig8", "fig9"):
        assert (out / "figures" / f"{fig}.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "figures" / "pm_walk.gif").read_bytes()[:6] == b"GIF89a"
    for method in ("cm", "pm"):
        assert len(list((out / "walks" / "heldout" / method).glob("pair*.npz"))) == 2
    report = (out / "report.md").read_text()
    assert "relative tolerance 0.5" in report and f"{paper.TABLE5_MEAN_T_S['cm']:g}" in report
    for link in re.findall(r"!\[[^]]*\]\(([^)]+)\)", report):
        assert (out / link).is_file(), link
    assert "## Held-out walks" in report and "**The CM/PM ratio of T.**" in report


def test_tiny_profile_is_complete_and_its_report_gathers_the_outputs(
    checkout_cli, tiny_checkout: Path
) -> None:
    dry = checkout_cli(tiny_checkout, "-n", "all", "--config", "profile=tiny")
    assert dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr
    html = tiny_checkout / "report.html"
    run = checkout_cli(tiny_checkout, "--report", str(html), "--config", "profile=tiny")
    assert run.returncode == 0, run.stderr[-2000:]
    text = html.read_text()
    for name in ("table5.csv", "table6.csv", "fig7.png", "fig8.png", "fig9.png", "pm_walk.gif"):
        assert name in text


def test_outputs_keep_the_umask(tiny_results: Path) -> None:
    # The workflow runs under pytest's umask; every output gets 0666 less it (not 0600).
    umask = os.umask(0o022)
    os.umask(umask)
    expected = 0o666 & ~umask
    outputs = [
        "config.yaml",
        "runs/0.npz",
        "dataset/summary.json",
        "models/joint0/epochs2/metrics.json",
        "walks/cm/trial1.npz",
        "tables/table5.csv",
        "report.md",
    ]
    for name in outputs:
        assert stat.S_IMODE((tiny_results / name).stat().st_mode) == expected, name


def dry_run_reasons(checkout_cli, checkout: Path, *config: str) -> dict[str, set[str]]:
    """A dry run's closing ``Reasons:`` section: reason (``params have changed since last
    execution``, ``input files updated by another job``, ...) -> the rules it names.
    ``config``: more ``--config`` items than ``profile=tiny``.

    (``snakemake --list-changes params`` cannot say this in Snakemake 9.27: it names one
    output of every job that has recorded params, changed or not.)
    """
    run = checkout_cli(checkout, "-n", "all", "--config", "profile=tiny", *config)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout + run.stderr
    if "Nothing to be done" in out:
        return {}
    section = out.split("\nReasons:\n", 1)[1].splitlines()
    reasons, reason = {}, None
    for line in section[1:]:  # after "(check individual jobs above for details)"
        if line.startswith("        "):
            reasons[reason] = {rule.strip() for rule in line.split(",")}
        elif line.startswith("    ") and line.endswith(":"):
            reason = line.strip().removesuffix(":")
        else:
            break
    return reasons


PARAMS = "params have changed since last execution"


def test_a_moved_checkout_reruns_nothing_and_a_code_change_reruns_what_runs_it(
    checkout_cli, tiny_checkout: Path, tmp_path: Path
) -> None:
    moved = tmp_path / "moved"
    shutil.copytree(tiny_checkout, moved, symlinks=True)  # mtimes kept
    assert dry_run_reasons(checkout_cli, moved) == {}  # no absolute path in any param

    def edited(module: str) -> dict[str, set[str]]:
        path = moved / "src" / "paperrepro" / module
        original = path.read_text()
        path.write_text(original + "# a comment changes the code hash\n")
        try:
            return dry_run_reasons(checkout_cli, moved)
        finally:
            path.write_text(original)

    # Params are compared only where no input changes: the rules downstream of a changed
    # one rerun for their updated inputs instead.
    planning = edited("planning/com_qp.py")
    slices = {"generate_runs_0_1", "generate_runs_2_2"}  # tiny: runs_per_job 2 of 3 runs
    assert slices | {"walk_cm_trials", "walk_heldout"} <= planning[PARAMS], planning
    rerun = set().union(*planning.values())
    assert {"train_joint_0_3", "gather_joint", "walk_pm_trials", "report"} <= rerun, planning
    assert not rerun & {"resolved_config", "robot"}, planning
    figures = edited("report/figures.py")
    assert figures[PARAMS] == {"fig3", "fig6", "fig7_fig8", "fig9"}, figures
    assert set().union(*figures.values()) == {"fig3", "fig6", "fig7_fig8", "fig9", "report", "all"}
    trainer = edited("learning/trainer.py")
    # The tiny profile's one chunk of 4 folds; gathering reruns for its updated inputs.
    assert trainer[PARAMS] == {"train_joint_0_3"}, trainer
    assert "gather_joint" in set().union(*trainer.values()), trainer
    assert dry_run_reasons(checkout_cli, moved) == {}


def test_a_deleted_run_reruns_its_slice_and_reslicing_reruns_no_run(
    checkout_cli, tiny_checkout: Path, tmp_path: Path
) -> None:
    work = tmp_path / "work"
    shutil.copytree(tiny_checkout, work, symlinks=True)
    runs = work / "results" / "tiny" / "runs"
    before = {path.name: RunRecord.from_npz(path).npz_arrays() for path in runs.glob("*.npz")}
    assert sorted(before) == ["0.npz", "1.npz", "2.npz"]
    # Another slicing of the same runs changes no run's params: only the resolved config,
    # which records every key, is written again.
    resliced = checkout_cli(
        work, "-n", "all", "--config", "profile=tiny", "overrides=datagen.runs_per_job=3"
    )
    assert resliced.returncode == 0, resliced.stderr[-2000:]
    assert re.search(r"^resolved_config\s+1$", resliced.stdout, re.MULTILINE), resliced.stdout
    assert "generate_runs" not in resliced.stdout and "clean_dataset" not in resliced.stdout
    (runs / "1.npz").unlink()
    dry = checkout_cli(work, "-n", "all", "--config", "profile=tiny")
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert re.search(r"^generate_runs_0_1\s+1$", dry.stdout, re.MULTILINE), dry.stdout
    assert "generate_runs_2_2" not in dry.stdout
    run = checkout_cli(work, "-c2", "--config", "profile=tiny", "--", "results/tiny/runs/1.npz")
    assert run.returncode == 0, run.stderr[-4000:]
    for name, arrays in before.items():  # the slice walked again: the same runs, clocks aside
        again = RunRecord.from_npz(runs / name).npz_arrays()
        for key in set(arrays) - set(TIMING_FIELDS):
            assert again[key].tobytes() == arrays[key].tobytes(), (name, key)
    log = (work / "results" / "tiny" / "logs" / "runs" / "0-1.log").read_text()
    assert "run 0: reached" in log and "run 1: reached" in log


TIMING_KEYS = {
    "wall_seconds",
    "train_seconds",
    "steps_per_second",
    "member_steps_per_second",
    "us_per_member_step",
}


def test_deleted_model_and_metrics_files_are_regenerated(
    checkout_cli, tiny_checkout: Path, tmp_path: Path
) -> None:
    import json

    work = tmp_path / "work"
    shutil.copytree(tiny_checkout, work, symlinks=True)
    models = work / "results" / "tiny" / "models"
    fold = models / "joint0" / "epochs4" / "fold0.keras"
    metrics = models / "joint1" / "epochs4" / "metrics.json"
    before = json.loads(metrics.read_text())
    fold.unlink()
    metrics.unlink()
    dry = checkout_cli(work, "-n", "all", "--config", "profile=tiny")
    assert dry.returncode == 0, dry.stderr[-2000:]
    # joint 0's chunk is trained again (and gathered); joint 1's chunks are only gathered.
    assert re.search(r"^train_joint_0_3\s+1$", dry.stdout, re.MULTILINE), dry.stdout
    assert re.search(r"^gather_joint\s+2$", dry.stdout, re.MULTILINE), dry.stdout
    for wildcards in ("joint=0, epochs=4", "joint=1, epochs=4"):
        assert wildcards in dry.stdout
    run = checkout_cli(work, "-c2", "all", "--config", "profile=tiny", timeout=1800)
    assert run.returncode == 0, run.stderr[-4000:]
    assert fold.is_file()
    after = json.loads(metrics.read_text())

    def untimed(record: dict) -> dict:
        kept = {k: v for k, v in record.items() if k not in TIMING_KEYS}
        kept["chunks"] = [chunk["folds"] for chunk in record["chunks"]]
        return kept

    assert untimed(after) == untimed(before)
    again = checkout_cli(work, "-n", "all", "--config", "profile=tiny")
    assert "Nothing to be done" in again.stdout + again.stderr


def test_a_final_model_trains_in_jobs_of_its_own_and_the_folds_stay(
    checkout_cli, tiny_checkout: Path, tmp_path: Path
) -> None:
    import json

    work = tmp_path / "work"
    shutil.copytree(tiny_checkout, work, symlinks=True)
    final = "overrides=train.final_model=true eval.fold_rule=all"
    reasons = dry_run_reasons(checkout_cli, work, final)
    rerun = set().union(*reasons.values())
    assert {"train_final", "gather_joint", "walk_pm_trials"} <= rerun, reasons
    assert "train_joint_0_3" not in rerun, reasons  # the folds do not depend on it
    models = work / "results" / "tiny" / "models" / "joint3"
    folds = {p: p.read_bytes() for p in models.glob("epochs*/fold*.keras")}
    target = "results/tiny/models/joint3/epochs4/metrics.json"
    run = checkout_cli(work, "-c2", "--config", "profile=tiny", final, "--", target)
    assert run.returncode == 0, run.stderr[-4000:]
    metrics = json.loads((models / "epochs4" / "metrics.json").read_text())
    assert metrics["final"]["member"] == 4 and metrics["final"]["train_samples"] > 0
    assert (models / "epochs4" / "final.keras").is_file()
    assert {p: p.read_bytes() for p in models.glob("epochs*/fold*.keras")} == folds
    log = (work / "results" / "tiny" / "logs" / "train" / "joint3_epochs4_final.log").read_text()
    assert "final model (member 4): epoch 4/4" in log
