# Configuration: composed once at parse time from Snakemake's own --config.
import ast
import functools
import hashlib
import os
import sys
from pathlib import Path

import paperrepro

from paperrepro.apps.cost import job_runtime_minutes
from paperrepro.config import (
    ConfigError,
    compose_from_snakemake,
    eval_setup,
    nearest_milestone,
    to_dict,
    walk_setup,
)
from paperrepro.jobs import chunk_name, fold_chunks
from paperrepro.robot.model import N_JOINTS, N_LEGS

try:
    CFG = compose_from_snakemake(config, config_dir=Path(workflow.basedir) / "config")
except ConfigError as exc:
    # One line, before any job starts.
    print(f"paperrepro: config error: {exc}", file=sys.stderr)
    sys.exit(1)

OUT = f"results/{CFG.exp}"
EPOCHS = list(CFG.train.epochs)
JOINTS = range(N_JOINTS)
FOLDS = range(CFG.train.n_splits * CFG.train.n_repeats)  # RepeatedKFold's, per joint


wildcard_constraints:
    run=r"\d+",
    joint=r"\d+",
    epochs=r"\d+",
    method="cm|pm",


# Package code is an input: each rule's params carry the hash of the code its script runs.
PACKAGE_DIR = Path(paperrepro.__file__).resolve().parent
SCRIPTS_DIR = Path(workflow.basedir) / "workflow" / "scripts"


def _module_file(module):
    """The source of ``paperrepro[.a.b]`` (a module or a package's __init__), or None."""
    base = PACKAGE_DIR.joinpath(*module.split(".")[1:])
    for path in (base.parent / f"{base.name}.py", base / "__init__.py"):
        if path.is_file():
            return path
    return None


# Cached: a Snakefile's rules hash the same files many times over (a rule per slice of runs),
# and the files do not change while Snakemake reads the workflow.
@functools.cache
def _imported_files(path, package):
    """The package files that importing ``path`` runs: its ``paperrepro`` imports, at any depth
    of the file (module level or inside functions), with every parent package's __init__."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module
            if node.level:  # relative: resolved against the importing file's package
                parts = package.split(".")
                parent = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{parent}.{node.module}" if node.module else parent
            # `from a import b` imports a, and a.b too where b is a submodule.
            names.append(base)
            names.extend(f"{base}.{alias.name}" for alias in node.names)
    files = set()
    for name in names:
        parts = name.split(".")
        if parts[0] != "paperrepro":
            continue
        for k in range(1, len(parts) + 1):
            found = _module_file(".".join(parts[:k]))
            if found is not None:
                files.add(found)
    return frozenset(files)


def code_files(script):
    """``workflow/scripts/{script}`` and every package file it imports, transitively: a dict
    of relative path (``workflow/scripts/X.py``, ``paperrepro/...``) to absolute path."""
    start = SCRIPTS_DIR / script
    files = {start: Path("workflow", "scripts", script).as_posix()}
    todo = [(start, "")]
    while todo:
        path, package = todo.pop()
        for found in _imported_files(path, package):
            if found not in files:
                rel = found.relative_to(PACKAGE_DIR.parent)
                files[found] = rel.as_posix()
                todo.append((found, ".".join(rel.parent.parts)))
    return {rel: path for path, rel in sorted(files.items(), key=lambda item: item[1])}


@functools.cache
def code_hash(script):
    """sha256 of :func:`code_files`, sorted by relative path, each path hashed with its
    contents: it does not depend on where the checkout lives, and changes exactly when code
    the rule runs does."""
    digest = hashlib.sha256()
    for rel, path in code_files(script).items():
        for part in (rel.encode(), path.read_bytes()):
            digest.update(part)
            digest.update(b"\0")
    return digest.hexdigest()


MODEL_DIR = f"{OUT}/models/joint{{joint}}/epochs{{epochs}}"
FOLD_FILE = f"{MODEL_DIR}/fold{{fold}}.keras"
# The training jobs of a joint and milestone: a chunk of train.folds_per_job folds each (all
# folds in one by default), each with its state in a folder of its own.
CHUNKS = fold_chunks(len(FOLDS), CFG.train.folds_per_job)


def chunk_dir(chunk):
    return f"{MODEL_DIR}/{chunk_name(chunk)}"


# A training job's params: the train config but for how its work is cut into jobs (the
# chunks are the rules themselves) and whether a final model is fitted (its own rule; the
# folds do not depend on it). Params are a rerun trigger; the checkpoint interval and the
# compile cache change no weight, so they reach the scripts through Snakemake's config
# instead, and changing them reruns nothing.
NOT_TRAIN_PARAMS = {"folds_per_job", "checkpoint_minutes", "compile_cache", "final_model"}
TRAIN_PARAMS = {k: v for k, v in to_dict(CFG.train).items() if k not in NOT_TRAIN_PARAMS}
config["paperrepro_execution"] = {
    "checkpoint_minutes": CFG.train.checkpoint_minutes,
    "compile_cache": CFG.train.compile_cache,
}
# Where the JAX jobs (training, walks) keep XLA's compiled programs between jobs (None: no
# cache); not a rule output, and no output depends on it (learning/compile_cache.py).
config["paperrepro_compile_cache"] = f"{OUT}/.cache/xla" if CFG.train.compile_cache else None


# train.final_model: one more model per joint and milestone, on every cycle (fold_rule=all).
FINAL_FILES = {
    "final": f"{MODEL_DIR}/final.keras",
    "final_state": f"{MODEL_DIR}/final_state.npz",
    "record": f"{MODEL_DIR}/final.json",
}


# Resources, sized from measurement: the benchmark files (wall s, max RSS MB) of the default
# profile's run on a 2-core machine (results/default/benchmarks; December 2026), on a quiet
# machine and under load: every rule but training and PM walks took at most 40 s and 250 MB;
# training jobs 1.14 GB with 4 folds per joint, and 1.66 GB with the paper's 960 folds (one
# epoch, measured apart); a PM walk job 1.02 GB (twelve Keras models loaded). Memory is at
# least twice the measured peak; runtimes (minutes, SLURM's unit) leave room for a loaded
# node. A retried training job (--retries) asks for proportionally more of both.
SMALL_MB = 1000  # the small rules' memory: at most 250 MB measured


def train_mem_mb(folds):
    """A training job's memory (MB) for ``folds`` folds: 1.14 GB measured at 4, 1.66 GB at
    960."""

    def mem_mb(wildcards, attempt):
        return (2000 + 2 * folds) * attempt

    return mem_mb


def train_runtime(folds):
    """A training job's minutes for ``folds`` folds (apps/cost.py, job_runtime_minutes)."""

    def runtime(wildcards, attempt):
        return job_runtime_minutes(CFG, int(wildcards.epochs), folds, attempt)

    return runtime


def previous_milestone(wildcards):
    """The milestone before this job's, or None for the first."""
    k = EPOCHS.index(int(wildcards.epochs))
    return EPOCHS[k - 1] if k else None


def epochs_left(wildcards):
    """A training job's priority: the epochs its joint's chain of milestones has still to
    train, this job's included. Without it Snakemake prefers the ready job with the largest
    input, so joints that have a state run on through their milestones while another has not
    started, and that joint then trains alone on one core at the end of the run."""
    return EPOCHS[-1] - (previous_milestone(wildcards) or 0)


def previous_state(pattern):
    """A training job's input: ``pattern`` (its state) at the milestone before, or none."""

    def previous(wildcards):
        epochs = previous_milestone(wildcards)
        if epochs is None:
            return []
        return expand(pattern, joint=wildcards.joint, epochs=epochs)

    return previous


# Evaluation walks (walk.smk, report.smk).
TRIALS = range(1, CFG.eval.trials + 1)
HELDOUT = range(1, CFG.eval.heldout_pairs + 1)
PM_EPOCHS = nearest_milestone(EPOCHS, CFG.eval.epochs)  # Table 5's and the held-out set's
WALK_PARAMS = {"setup": to_dict(eval_setup(CFG)), "backend": CFG.train.backend}
# CM's first trials again, each cycle's MIQP solved by SCIP (planner.miqp.solver=scip).
SCIP_TRIALS = range(1, CFG.eval.scip_trials + 1)
SCIP_WALK_PARAMS = (
    {
        **WALK_PARAMS,
        "setup": to_dict(eval_setup(CFG, miqp_solver="scip", trials=CFG.eval.scip_trials)),
    }
    if SCIP_TRIALS
    else WALK_PARAMS
)


def pm_trials(epochs):
    """PM's trial records at milestone ``epochs``, trial-major."""
    return expand(rules.walk_pm_trials.output.walks, epochs=epochs)


def all_pm_trials():
    """PM's trial records at every milestone, milestone-major."""
    return [path for epochs in EPOCHS for path in pm_trials(epochs)]


def heldout(method):
    return expand(rules.walk_heldout.output.walks, method=method)


def joint_metrics(epochs):
    """Each joint's metrics.json at milestone ``epochs``, joint-index order."""
    return expand(rules.gather_joint.output.metrics, joint=JOINTS, epochs=epochs)


def joint_folds(epochs):
    """The models a PM walk at milestone ``epochs`` reads: fold ``eval.fold`` of each joint
    (``eval.fold_rule=fixed``), every fold (``best`` picks each joint's by its metrics), or
    each joint's final model (``all``)."""
    choice = CFG.eval.fold_rule
    folds = expand(FOLD_FILE, fold=FOLDS, allow_missing=True)
    if choice == "fixed":
        folds = [folds[CFG.eval.fold]]
    elif choice == "all":
        folds = [FINAL_FILES["final"]]
    return expand(folds, joint=JOINTS, epochs=epochs)


def all_models(wildcards):
    """Every output of every training and gathering job (rule all).

    An input function, not a list: Snakemake 9.27 hashes a rule's named input list once per
    file in it when it looks up dependencies, quadratic in the paper's 80640 fold models.
    """
    patterns = [*rules.gather_joint.output]
    for chunk in CHUNKS:
        patterns += getattr(rules, train_rule(chunk)).output
    if CFG.train.final_model:
        patterns += rules.train_final.output
    return expand(patterns, joint=JOINTS, epochs=EPOCHS)


def train_rule(chunk):
    """The name of the rule that trains ``chunk`` of each joint's folds."""
    return f"train_joint_{chunk.start}_{chunk.stop - 1}"
