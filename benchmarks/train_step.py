"""One member-step of the stacked JAX trainer against plain Keras on TensorFlow, batch size 1.

A member-step is one sample through one fold's Table-4 model: forward, backward and the
Adam update. The stacked trainer (``paperrepro.learning.stacked``, JAX backend, XLA,
one ``lax.scan`` over a whole epoch of ``STEPS`` steps per execution) is timed for several
member counts K; its cost per member-step is the wall time divided by steps x K. The
baseline is the paper's setup, ``model.fit(X, Y, batch_size=1)`` of one Table-4 model on
the TensorFlow backend (Keras' default compile), timed in a child process because the
backend is fixed per process. Both use the same thread count (default 1: on this 2-core
machine two single-threaded jobs side by side beat one two-threaded job). The trainer's group
(K = 4) and the baseline are timed in ``--rounds`` (3) alternating rounds and each reported as
the median of its rounds: the clock of these shared cores drifts by 10-30% within minutes,
and two figures taken minutes apart would measure the drift.

It then times what the workflow runs: ``JOBS`` (2) training jobs at once, each its own
process on one thread, as ``snakemake -c2`` runs them on two cores. Each job calls the
trainer's real code path, :func:`paperrepro.learning.trainer.train_folds` (one joint's
``N_SPLITS`` folds to ``--job-epochs`` epochs on synthetic cycle-shaped data of the paper's
2508 cycles, with its evaluation, progress logging and saved ``.keras`` models and state), as
the workflow's training script calls it: its folds' rows read from a file made once (as the
``folds`` rule makes ``models/folds.npz``), Matplotlib refused, and XLA's programs from a
shared compile cache that a one-epoch job fills first, as a run's earlier jobs fill it for
the later ones. It reports the member-steps/s of each job's metrics and of its last progress
line. Their rate counts each group's start (with the fused kernel nothing is compiled for
training; the scan of Keras' step loads its cached program); the workflow's jobs pay it too.

From the same measurements it extrapolates the training cost of the paper profile (12
joints x 4 folds x 240 repeats x 1881 steps x 10000 epochs: the milestones resume, so the
sweep costs its last milestone) and of the default profile, in CPU-hours.

Last stdout line: JSON with ``us_per_member_step`` (at the trainer's group size, one job
alone), ``baseline_us_per_step`` (medians of the rounds), ``ratio`` (of the two), ``rounds``
(each round's pair), the per-K figures, the two jobs' figures
(``jobs_us_per_member_step``: the slower job's; ``jobs_member_steps_per_second``: the slower
job's, from its metrics; ``jobs_logged_member_steps_per_second``: from its last progress
line; ``jobs_silent_rows``: each job's fraction of silent kernel rows at its end, see
:func:`silent_rows`) and the extrapolations. The jobs train from a fresh start on synthetic
data, whose units fall silent faster than the dataset's: their rate is this data's, and the
workflow's own logs give the dataset's.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from paperrepro.experiments.cycles import PAPER_CYCLES
from paperrepro.learning.backend import configure, without_matplotlib, without_tensorflow

REPO = Path(__file__).resolve().parents[1]
N_SPLITS = 4  # the paper's RepeatedKFold
STEPS = PAPER_CYCLES - PAPER_CYCLES // N_SPLITS  # 1881 training samples per fold
MEMBERS = (1, 2, 4, 8, 16, 32)
JOBS = 2  # training jobs at once: snakemake -c2 on the two cores
JOB_EPOCHS = 200  # the default profile's last milestone trains 200 epochs (200 -> 400)
ROUNDS = 3  # the trainer's group and the baseline, alternating
RANDOM_STATE = 1  # RepeatedKFold's, as the profiles'
RATE = re.compile(r"\(([\d,]+) member-steps/s")


def synthetic(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Cycle-shaped data: X (n, 4) m, Y (n, 240) rad."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (n, 4)).astype("float32")
    t = np.linspace(0.0, 1.0, 240, dtype="float32")
    Y = 0.3 * np.sin(2 * np.pi * t[None] + X[:, :1]) + 0.1 * X[:, 2:3] * np.cos(4 * np.pi * t)
    return X, Y.astype("float32")


def random_rows(n: int, members: int, steps: int, epochs: int, seed: int) -> np.ndarray:
    """Rows as the trainer feeds them, (epochs * steps, members): each member a random
    training fold of ``steps`` of ``n`` cycles, in a fresh order every epoch."""
    from paperrepro.learning import stacked as st

    rng = np.random.default_rng(seed)
    train_idx = np.stack([np.sort(rng.permutation(n)[:steps]) for _ in range(members)])
    orders = np.stack(
        [np.stack([rng.permutation(steps) for _ in range(members)]) for _ in range(epochs)]
    )
    return st.epoch_rows(train_idx, orders)


def time_stacked(members: int, steps: int, epochs: int, fused: bool | None = None) -> dict:
    """Seconds per member-step of a stacked model of ``members`` folds (after a first epoch), with
    the trainer's step (``fused=None``), the fused epoch or the scan of Keras' step."""
    from paperrepro.learning import stacked as st

    X, Y = synthetic(PAPER_CYCLES)
    # As the trainer: each step gathered as it runs.
    rows = random_rows(len(X), members, steps, epochs + 1, seed=members)
    model = st.compile_stacked(st.initial_stacked(range(members)), 0.001, steps)
    scan = st.EpochScan(model, fused=fused)
    start = time.perf_counter()
    scan.fit(X, Y, rows[:steps], steps)  # the first epoch (the scan compiles in it)
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    losses = scan.fit(X, Y, rows[steps:], steps, initial_epoch=1)
    seconds = time.perf_counter() - start
    assert np.all(np.isfinite(losses)) and np.all(losses[-1] < losses[0] * 1.5)
    state = [*model.get_weights(), *(np.asarray(v.value) for v in model.optimizer.variables)]
    return {
        "members": members,
        # The trained weights and Adam's variables: equal digests, equal bits.
        "digest": hashlib.sha256(
            b"".join(np.ascontiguousarray(x).tobytes() for x in state)
        ).hexdigest(),
        "us_per_member_step": seconds / (epochs * steps * members) * 1e6,
        "us_per_step": seconds / (epochs * steps) * 1e6,
        "first_epoch_s": compile_s,
    }


def print_stacked(k: int, row: dict, note: str = "") -> None:
    print(
        f"stacked JAX, K={k:3d}: {row['us_per_member_step']:7.2f} us/member-step "
        f"({row['us_per_step']:8.1f} us/step, first epoch {row['first_epoch_s']:.1f} s){note}"
    )


def baseline_child(steps: int, threads: int) -> None:
    """In this process: plain Keras (TensorFlow) ``fit(batch_size=1)`` of one model."""
    configure("tensorflow", threads)
    import keras

    from paperrepro.learning.model import compile_table4, table4_model

    X, Y = synthetic(steps, seed=1)
    model = compile_table4(table4_model(0))
    model.fit(X[:64], Y[:64], batch_size=1, epochs=1, verbose=0)  # traces the step
    start = time.perf_counter()
    model.fit(X, Y, batch_size=1, epochs=1, verbose=0)
    seconds = time.perf_counter() - start
    result = {
        "backend": keras.backend.backend(),
        "jit_compile": bool(model.jit_compile),
        "us_per_step": seconds / steps * 1e6,
    }
    print(json.dumps(result))


def run_baseline(steps: int, threads: int) -> dict:
    run = subprocess.run(
        [sys.executable, __file__, "--baseline-child", f"--steps={steps}", f"--threads={threads}"],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "PYTHONPATH": str(REPO / "src")},
    )
    if run.returncode != 0:
        raise SystemExit(f"baseline process failed: {run.stderr.strip().splitlines()[-1:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def silent_rows(state) -> float:
    """The fraction of the kernels' rows (all members and layers of a saved ``state.npz``)
    whose first moments are all zero: the rows that ``mlp_epoch.cc`` updates without the
    divider while their input is zero (units switched off long enough). The fused kernel's
    cost per member-step falls as they grow, so a job's rate depends on its data."""
    rows = [np.all(state[name] == 0, axis=-1) for name in state.files if name.startswith("m_W")]
    return round(sum(int(r.sum()) for r in rows) / sum(r.size for r in rows), 3)


def job_child(joint: int, epochs: int, threads: int, out: str, tmp: str) -> None:
    """In this process: one workflow training job, ``train_folds`` of joint ``joint``'s
    folds, with the folds file and compile cache in ``tmp``."""
    configure("jax", threads)
    without_tensorflow()  # as the workflow's training script
    without_matplotlib()
    from paperrepro.config import TrainConfig
    from paperrepro.jobs import chunk_name
    from paperrepro.learning.compile_cache import compile_cache
    from paperrepro.learning.trainer import train_folds

    lines: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda record: lines.append(record.getMessage())
    trainer_log = logging.getLogger("paperrepro.learning.trainer")
    trainer_log.addHandler(handler)
    trainer_log.setLevel(logging.INFO)
    X, Y = synthetic(PAPER_CYCLES, seed=2 + joint)
    cfg = TrainConfig(
        backend="jax",
        epochs=(epochs,),
        batch_size=1,
        learning_rate=0.001,
        n_splits=N_SPLITS,
        n_repeats=1,
        random_state=RANDOM_STATE,
        seed=0,
        final_model=False,
        folds_per_job=None,
        checkpoint_minutes=None,
        compile_cache=True,
    )
    folds = range(N_SPLITS)
    cpu = time.process_time()
    with compile_cache(Path(tmp) / "cache"):
        metrics = train_folds(
            X,
            Y,
            joint,
            cfg,
            epochs,
            None,
            Path(out) / chunk_name(folds),
            folds=folds,
            models_dir=out,
            threads=threads,
            folds_file=Path(tmp) / "folds.npz",
        )
    cpu = time.process_time() - cpu
    rates = [float(m.group(1).replace(",", "")) for line in lines if (m := RATE.search(line))]
    with np.load(Path(out) / chunk_name(folds) / "state.npz") as state:
        silent = silent_rows(state)
    print(
        json.dumps(
            {
                "joint": joint,
                "member_steps_per_second": metrics["member_steps_per_second"],
                "us_per_member_step": metrics["us_per_member_step"],
                "logged_member_steps_per_second": rates[-1],
                "train_seconds": metrics["train_seconds"],
                "wall_seconds": metrics["wall_seconds"],
                # The job's CPU time (evaluation and saving included) per member-step: what
                # the wall figures would be on two cores nothing else uses.
                "cpu_us_per_member_step": cpu
                / (epochs * metrics["train_samples"] * N_SPLITS)
                * 1e6,
                "silent_rows": silent,
            }
        )
    )


def _start_job(joint: int, epochs: int, threads: int, tmp: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            __file__,
            f"--job-child={joint}",
            f"--job-epochs={epochs}",
            f"--threads={threads}",
            f"--out={tmp}/epochs{epochs}/joint{joint}",
            f"--tmp={tmp}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO / "src")},
    )


def _report(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"training job failed: {err.strip().splitlines()[-1:]}")
    return json.loads(out.strip().splitlines()[-1])


def run_jobs(jobs: int, epochs: int, threads: int) -> list[dict]:
    """``jobs`` training jobs started at once, each in its own process; their reports.

    First the folds file (as the ``folds`` rule) and a one-epoch job that fills the compile
    cache, so that the timed jobs start as most of a run's training jobs do."""
    from paperrepro.learning.folds import save_folds, trimmed_size

    with tempfile.TemporaryDirectory(prefix="train_step_jobs") as tmp:
        n_used = trimmed_size(PAPER_CYCLES, N_SPLITS)
        save_folds(f"{tmp}/folds.npz", n_used, N_SPLITS, 1, RANDOM_STATE)
        _report(_start_job(0, 1, threads, tmp))
        procs = [_start_job(j, epochs, threads, tmp) for j in range(jobs)]
        return [_report(proc) for proc in procs]


def cpu_hours(member_steps: float, us: float, threads: int) -> float:
    """CPU-hours of ``member_steps`` at ``us`` wall microseconds each on ``threads`` cores."""
    return member_steps * us * threads / 3.6e9


def profile_cost(us_group: float, us_k4: float, baseline_us: float, threads: int) -> dict:
    """Extrapolated training CPU-hours of the paper and default profiles (compile excluded):
    ``paperrepro cost``'s member-steps at this run's rates. The default profile's cycles are
    its dataset's if ``results/`` holds one, else the paper's rate per run."""
    from paperrepro.apps.cost import cost, expected_cycles
    from paperrepro.config import compose

    out = {}
    for name in ("paper", "default"):
        cfg = compose(profile=name)
        cycles = expected_cycles(cfg)
        dataset = REPO / "results" / cfg.exp / "dataset" / "cycles.npz"
        if name != "paper" and dataset.is_file():
            with np.load(dataset) as data:
                cycles = len(data["X"])
        folds = cfg.train.n_splits * cfg.train.n_repeats
        us = us_k4 if folds <= 4 else us_group  # one stack of <= 4 folds, else full groups
        figures = cost(cfg, cycles, us)
        member_steps = figures["member_steps"]
        out[name] = {
            "joints": figures["joints"],
            "folds_per_joint": folds,
            "steps_per_epoch": figures["train_samples_per_fold"],
            "epochs": figures["milestones"][-1],
            "cycles": cycles,
            "member_steps": member_steps,
            "cpu_hours": round(cpu_hours(member_steps, us, threads), 3),
            "baseline_cpu_hours": round(cpu_hours(member_steps, baseline_us, threads), 1),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", default=",".join(map(str, MEMBERS)), help="K values")
    parser.add_argument("--steps", type=int, default=STEPS, help="steps per epoch")
    parser.add_argument("--epochs", type=int, default=3, help="timed epochs per K")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--rounds", type=int, default=ROUNDS, help="alternating rounds of the group and baseline"
    )
    parser.add_argument("--jobs", type=int, default=JOBS, help="training jobs at once (0: none)")
    parser.add_argument("--job-epochs", type=int, default=JOB_EPOCHS, help="epochs per job")
    parser.add_argument("--baseline-child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--job-child", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--out", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--tmp", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.baseline_child:
        baseline_child(args.steps, args.threads)
        return
    if args.job_child is not None:
        job_child(args.job_child, args.job_epochs, args.threads, args.out, args.tmp)
        return

    configure("jax", args.threads)
    from paperrepro.learning.trainer import DEFAULT_MAX_MEMBERS

    if args.rounds < 1:
        raise SystemExit(f"--rounds={args.rounds}: expected at least 1")
    members = sorted({int(k) for k in args.members.split(",")} | {4, DEFAULT_MAX_MEMBERS})
    by_k = {}
    for k in members:
        if k != DEFAULT_MAX_MEMBERS:
            by_k[k] = time_stacked(k, args.steps, args.epochs)
            print_stacked(k, by_k[k])
    # The trainer's group and the baseline in alternating rounds, each the median of its own.
    rounds = []
    for r in range(args.rounds):
        group = time_stacked(DEFAULT_MAX_MEMBERS, args.steps, args.epochs)
        print_stacked(DEFAULT_MAX_MEMBERS, group, f" (round {r + 1} of {args.rounds})")
        baseline = run_baseline(args.steps, args.threads)
        print(
            f"plain Keras fit, {baseline['backend']} backend, batch 1: "
            f"{baseline['us_per_step']:.1f} us/step (jit_compile={baseline['jit_compile']}) "
            f"(round {r + 1} of {args.rounds})"
        )
        rounds.append((group, baseline))
    by_k[DEFAULT_MAX_MEMBERS] = {
        key: float(np.median([g[key] for g, _ in rounds]))
        for key in ("us_per_member_step", "us_per_step", "first_epoch_s")
    }
    baseline_us = float(np.median([b["us_per_step"] for _, b in rounds]))
    baseline = {**rounds[0][1], "us_per_step": baseline_us}
    best = min(by_k, key=lambda k: by_k[k]["us_per_member_step"])
    # The same group in the scan of Keras' own step (the same bits), in this run: what the
    # fused epoch gains.
    from paperrepro.learning import fused_adam

    print(fused_adam.describe())
    keras_update = None
    if fused_adam.available():
        keras_update = time_stacked(DEFAULT_MAX_MEMBERS, args.steps, args.epochs, fused=False)
        print(
            f"stacked JAX, K={DEFAULT_MAX_MEMBERS:3d}, Keras' stateless_apply: "
            f"{keras_update['us_per_member_step']:7.2f} us/member-step"
        )
    jobs = run_jobs(args.jobs, args.job_epochs, args.threads) if args.jobs else []
    for job in jobs:
        print(
            f"training job {job['joint']} of {len(jobs)} at once ({args.job_epochs} epochs): "
            f"{job['us_per_member_step']:.2f} us/member-step, "
            f"{job['member_steps_per_second']:,.0f} member-steps/s "
            f"(last progress line {job['logged_member_steps_per_second']:,.0f}), "
            f"train {job['train_seconds']:.1f} s of {job['wall_seconds']:.1f} s; "
            f"CPU {job['cpu_us_per_member_step']:.2f} us/member-step; "
            f"silent rows at the end {job['silent_rows']:.1%}"
        )
    ours = by_k[DEFAULT_MAX_MEMBERS]["us_per_member_step"]
    ratio = baseline["us_per_step"] / ours
    cost = profile_cost(ours, by_k[4]["us_per_member_step"], baseline["us_per_step"], args.threads)
    print(
        f"stacked at K={DEFAULT_MAX_MEMBERS} (the trainer's group size): {ours:.2f} "
        f"us/member-step against plain Keras' {baseline['us_per_step']:.1f} us/step (medians of "
        f"{args.rounds} rounds), {ratio:.0f}x faster; best K={best} "
        f"({by_k[best]['us_per_member_step']:.2f} us), {args.threads} thread(s)"
    )
    for name, c in cost.items():
        print(
            f"{name} profile: {c['joints']} joints x {c['folds_per_joint']} folds x "
            f"{c['steps_per_epoch']} steps x {c['epochs']} epochs = {c['member_steps']:.3g} "
            f"member-steps: {c['cpu_hours']:.3g} CPU-h stacked, "
            f"{c['baseline_cpu_hours']:.4g} CPU-h plain Keras"
        )
    result = {
        "benchmark": "train_step",
        "backend": "jax",
        "members": DEFAULT_MAX_MEMBERS,
        "steps": args.steps,
        "threads": args.threads,
        "us_per_member_step": round(ours, 3),
        "baseline_backend": baseline["backend"],
        "baseline_us_per_step": round(baseline["us_per_step"], 2),
        "ratio": round(ratio, 1),
        "rounds": [
            {
                "us_per_member_step": round(g["us_per_member_step"], 3),
                "baseline_us_per_step": round(b["us_per_step"], 2),
            }
            for g, b in rounds
        ],
        "best_members": best,
        "fused_adam": fused_adam.status() is None,
        "keras_update_us_per_member_step": (
            round(keras_update["us_per_member_step"], 3) if keras_update else None
        ),
        "us_per_member_step_by_members": {
            str(k): round(v["us_per_member_step"], 3) for k, v in by_k.items()
        },
        "paper_cpu_hours": cost["paper"]["cpu_hours"],
        "paper_baseline_cpu_hours": cost["paper"]["baseline_cpu_hours"],
        "default_cpu_hours": cost["default"]["cpu_hours"],
        "default_baseline_cpu_hours": cost["default"]["baseline_cpu_hours"],
        "jobs": len(jobs),
        "job_epochs": args.job_epochs,
        "jobs_us_per_member_step": max(
            (round(j["us_per_member_step"], 3) for j in jobs), default=None
        ),
        "jobs_cpu_us_per_member_step": max(
            (round(j["cpu_us_per_member_step"], 3) for j in jobs), default=None
        ),
        "jobs_member_steps_per_second": min(
            (round(j["member_steps_per_second"]) for j in jobs), default=None
        ),
        "jobs_logged_member_steps_per_second": min(
            (round(j["logged_member_steps_per_second"]) for j in jobs), default=None
        ),
        "jobs_silent_rows": [j["silent_rows"] for j in jobs],
        "goal_us_per_member_step": 8.0,
        "goal_ratio": 200.0,
        "goal_jobs_member_steps_per_second": 125000,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
