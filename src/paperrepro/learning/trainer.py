"""Train the RepeatedKFold models of one joint up to one epoch milestone, resumably.

One job = one joint j, one milestone E and one chunk of the joint's folds
(``train.folds_per_job``; default all of them): :func:`train_folds`. The dataset's cycles are
split by ``RepeatedKFold(n_splits, n_repeats, random_state)``; fold f (f = repeat * n_splits
+ split) is one member of the stacked model of :mod:`paperrepro.learning.stacked`: a Table-4
MLP initialised by ``table4_model(seed_f)``, trained with batch size 1 on its own training
part in its own per-epoch order and evaluated on its held-out part. Milestone E resumes from
the state saved at the previous milestone, so the sweep 10, 50 costs 50 epochs, not 60, and
E = 50 equals an uninterrupted 50-epoch run. Inside a milestone a job saves its state every
``train.checkpoint_minutes`` (:class:`Checkpoints`), and a killed job's rerun resumes from it
exactly. :func:`gather_joint` joins the chunks of a joint and milestone into its metrics and
loss history; :func:`train_joint` runs every job of a joint in one process.

Trimming: when the number of cycles n is not a multiple of ``n_splits`` the folds would
have unequal training sizes, and every member of one stacked model must take the same
number of steps; so the last ``n % n_splits`` cycles are dropped before splitting (their
count is ``samples_trimmed`` in ``metrics.json``). The paper's 2508 cycles and 4 folds need
no trimming.

Seeds (all derived from ``train.seed``, the joint and the fold, never from the grouping or
the chunks; :mod:`paperrepro.learning.folds`): fold f of joint j is initialised by
``table4_model(member_seed(seed, j, f))`` and draws its epoch orders from its own ``numpy``
Generator, whose state is saved, so a resumed run draws the same orders as an uninterrupted
one, and a fold's weights do not depend on which chunk trains it (a test).

The final model (``train.final_model``, served by ``eval.fold_rule=all``): one more member
per joint, fitted on every used cycle with nothing held out, the usual Keras practice after
a k-fold evaluation, by a job of its own (:func:`train_final`). It is member F of the joint
(F = the number of folds) for its seeds, ``table4_model(member_seed(seed, j, F))`` and its
own order Generator, and trains for the same E epochs with the same optimiser and batch size
1, resuming from the previous milestone's ``final_state.npz`` like the folds. It takes n_used
steps per epoch where a fold takes n_train, so it is a stacked model of its own, and the
folds' outputs do not depend on it. A stacked model of one member is lowered by XLA
otherwise than one of several, so the final model agrees with a plain Keras fit to about a
float32 ulp per step, not bit for bit as the folds do (so would a fold trained alone, which
is why ``train.folds_per_job`` must leave at least two folds in every job); it is still
deterministic, and resuming equals an uninterrupted run.

The pieces: :func:`start_state` (fresh, or the previous milestone's
:class:`~paperrepro.learning.state.TrainingState`, checked), :func:`train_group` (one stacked
model's folds from their state to the milestone, no files), :func:`evaluate_folds` (train
and test MSE of every fold), :func:`joint_metrics` and, at the edge,
:func:`write_fold_models` and :func:`write_outputs`.

Outputs in the milestone's folder ``models/joint{j}/epochs{E}/`` (each written to a
temporary name and renamed; a job's record last, so its presence marks the job complete,
and a stale one is removed first):

- ``fold{f}.keras`` (by the chunk's job): fold f as a plain compiled Table-4 model with its
  trained weights and Adam state, loadable with ``keras.saving.load_model`` alone;
- ``folds{a}-{b}/state.npz`` and ``folds{a}-{b}/metrics.json`` (by the job of folds a..b):
  everything to resume (:class:`~paperrepro.learning.state.TrainingState`), and the chunk's
  record;
- with ``train.final_model``: ``final.keras`` (the final model, as a fold's file),
  ``final_state.npz`` (its state, one member; its loss history is there) and ``final.json``;
- ``loss.csv`` (by :func:`gather_joint`): epoch 1..E, the mean over folds and each fold's
  mean training loss of that epoch (the MSE over the epoch's samples before each update,
  rad^2);
- ``metrics.json`` (by :func:`gather_joint`): per fold the train and test MSE (rad^2) and
  RMSE (rad) of the trained model, their mean and standard deviation over folds (ddof 0),
  the epochs, the trimming, the backend and the timing (``wall_seconds`` of the jobs;
  ``train_seconds`` inside ``fit``, XLA compilation included, from which the step rates are
  computed; ``chunks``: each job's folds and times); with ``train.final_model`` also
  ``final``: the final model's member, seed, train MSE (rad^2) and RMSE (rad) over every used
  cycle (no test figure: none is held out), last epoch's loss and ``train_seconds`` (not
  counted in the folds' step rates).

Determinism: the same data, config and seed give bit-identical weights (XLA on CPU with a
fixed thread count), whatever the chunks. Import of Keras is deferred until a job runs, so a
caller can first call :func:`paperrepro.learning.backend.configure`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from paperrepro.config import TrainConfig
from paperrepro.io import atomic_path, write_text
from paperrepro.jobs import chunk_name, fold_chunks
from paperrepro.learning.dataset import Dataset, DatasetError
from paperrepro.learning.folds import (
    draw_orders,
    fold_indices,
    load_folds,
    member_groups,
    member_seed,
    order_generator,
    restored_generator,
    trimmed_size,
)
from paperrepro.learning.state import (
    WEIGHT_NAMES,
    StateSettings,
    TrainingError,
    TrainingState,
    final_state_file,
    state_file,
)
from paperrepro.robot.model import JOINT_NAMES, N_JOINTS

DEFAULT_MAX_MEMBERS = 4  # members per stacked model: the fastest in benchmarks/train_step.py
CALL_EPOCHS = 10  # epochs per fit call at most: a checkpoint can follow each call
CHUNK_BYTES = 64 * 2**20  # the epochs laid out for one fit call stay below this
OUTPUTS = 240
# The final model's optimizers are named, not auto-numbered, so that the folds' optimizers
# of later jobs in the same process are named ("adam_7") as without the final model.
FINAL_OPTIMIZER = "adam_final"

log = logging.getLogger(__name__)

OnEpoch = Callable[[int, np.ndarray], None]


# --------------------------------------------------------------------------- inputs


def load_joint(path: str | os.PathLike[str], joint: int) -> tuple[np.ndarray, np.ndarray]:
    """``cycles.npz`` -> X (n, 4) m and joint ``joint``'s targets Y (n, 240) rad.

    Raises :class:`DatasetError` (one line naming the file) if it is missing or unreadable.
    """
    _check_joint(joint)
    dataset = Dataset.from_npz(path)
    return dataset.X, dataset.Y[:, :, joint]


def _check_joint(joint: int) -> None:
    if isinstance(joint, bool) or not isinstance(joint, int | np.integer):
        raise TrainingError(f"joint={joint!r}: expected an integer in 0..{N_JOINTS - 1}")
    if not 0 <= joint < N_JOINTS:
        raise TrainingError(f"joint={joint}: expected an integer in 0..{N_JOINTS - 1}")


def _check_job(joint: int, milestone: int, cfg: TrainConfig, max_members: int) -> None:
    _check_joint(joint)
    if isinstance(milestone, bool) or not isinstance(milestone, int | np.integer) or milestone < 1:
        raise TrainingError(f"milestone={milestone!r}: expected a positive number of epochs")
    if cfg.batch_size != 1:
        raise TrainingError(
            f"train.batch_size={cfg.batch_size}: the stacked trainer supports only 1 (the paper's)"
        )
    if max_members < 1:
        raise TrainingError(f"max_members={max_members}: expected at least 1")


def used_cycles(X: np.ndarray, Y_joint: np.ndarray, n_splits: int) -> tuple[np.ndarray, ...]:
    """The checked cycles trimmed to a multiple of ``n_splits``, as float32 X and Y_joint.

    Raises :class:`DatasetError` for shapes other than (n, 4) and (n, 240), non-finite
    values, or fewer than ``n_splits`` cycles.
    """
    X = np.asarray(X)
    Y_joint = np.asarray(Y_joint)
    if X.ndim != 2 or X.shape[1] != 4 or Y_joint.shape != (len(X), OUTPUTS):
        raise DatasetError(
            f"X {X.shape} and Y_joint {Y_joint.shape}: expected (n, 4) and (n, {OUTPUTS})"
        )
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y_joint))):
        raise DatasetError("X or Y_joint has non-finite values: expected finite cycles")
    n_used = trimmed_size(len(X), n_splits)
    if n_used < n_splits:
        raise DatasetError(
            f"{len(X)} cycles: expected at least train.n_splits={n_splits} for the folds"
        )
    return X[:n_used].astype(np.float32), Y_joint[:n_used].astype(np.float32)


def _fingerprint(X: np.ndarray, Y: np.ndarray) -> str:
    digest = hashlib.sha256()
    for a in (X, Y):
        a = np.ascontiguousarray(a, dtype=np.float32)
        digest.update(str(a.shape).encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def state_settings(joint: int, cfg: TrainConfig, X: np.ndarray, Y_joint: np.ndarray):
    """The :class:`StateSettings` of training joint ``joint`` on the used cycles X, Y_joint."""
    return StateSettings(
        joint=int(joint),
        backend=cfg.backend,
        batch_size=cfg.batch_size,
        learning_rate=cfg.learning_rate,
        n_splits=cfg.n_splits,
        n_repeats=cfg.n_repeats,
        random_state=cfg.random_state,
        seed=cfg.seed,
        samples_used=len(X),
        data_sha256=_fingerprint(X, Y_joint),
    )


def _keras_backend(cfg: TrainConfig, threads: int) -> str:
    """Configure the backend if Keras is not imported yet; the one Keras runs on."""
    from paperrepro.learning.backend import configure, current_backend

    if current_backend() is None:
        configure(cfg.backend, threads)
    import keras

    backend = keras.backend.backend()
    if backend != cfg.backend:
        raise TrainingError(
            f"train.backend={cfg.backend!r} but keras runs on {backend!r} in this process: "
            "call backend.configure(train.backend, threads) before importing keras"
        )
    return backend


# --------------------------------------------------------------------------- the pieces


def start_state(
    previous: str | os.PathLike[str] | None,
    settings: StateSettings,
    milestone: int,
    folds: range,
) -> TrainingState:
    """Epoch 0 of the folds ``folds``, or the state at ``previous`` checked to continue them
    to ``milestone``.

    Raises :class:`TrainingError` (one line naming the file) for a missing, unreadable or
    foreign state, one of other folds, or one already at ``milestone``.
    """
    if previous is not None:
        path = state_file(previous)
        state = TrainingState.load(path)
        state.check_continues(settings, milestone, path)
        if state.fold_range != folds:
            raise TrainingError(
                f"{path}: state of folds {state.first_fold}-{state.fold_range.stop - 1}, "
                f"expected folds {folds.start}-{folds.stop - 1} (train.folds_per_job changed?)"
            )
        return state
    return _fresh_state(settings, folds)


def start_final_state(
    previous: str | os.PathLike[str] | None, settings: StateSettings, milestone: int, member: int
) -> TrainingState:
    """Epoch 0 of the final model (member ``member``), or its state beside ``previous``.

    ``previous`` is the previous milestone's ``state.npz`` or folder, as for
    :func:`start_state`; the final model's state is its ``final_state.npz``. Raises
    :class:`TrainingError` (one line naming the file) if it is missing (that milestone was
    trained without ``train.final_model``), unreadable, foreign, or already at ``milestone``.
    """
    if previous is None:
        return _fresh_state(settings, range(member, member + 1))
    path = previous_final_state(previous)
    state = TrainingState.load(path)
    state.check_continues(settings, milestone, path)
    if state.fold_range != range(member, member + 1):
        raise TrainingError(
            f"{path}: state of members {list(state.fold_range)}, expected the final model "
            f"[{member}] alone"
        )
    return state


def previous_final_state(previous: str | os.PathLike[str]) -> Path:
    """The final model's state beside ``previous``; :class:`TrainingError` if there is none."""
    path = final_state_file(previous)
    if not path.is_file():
        raise TrainingError(
            f"{path}: no final model state: expected the final_state.npz of the previous "
            "milestone, trained with train.final_model=true"
        )
    return path


def _fresh_state(settings: StateSettings, members: range) -> TrainingState:
    """Epoch 0 of ``members``: Table-4 initial weights and order Generators by member."""
    from paperrepro.learning import stacked as st

    seed, joint = settings.seed, settings.joint
    model = st.initial_stacked([member_seed(seed, joint, f) for f in members])
    generators = [order_generator(seed, joint, f) for f in members]
    fresh = TrainingState.fresh(
        settings, st.stacked_weights(model), [g.bit_generator.state for g in generators]
    )
    return dataclasses.replace(fresh, first_fold=members.start)


def train_group(
    model,
    start: TrainingState,
    X: np.ndarray,
    Y_joint: np.ndarray,
    train_idx: np.ndarray,
    milestone: int,
    on_epoch: OnEpoch | None = None,
    checkpoints: Checkpoints | None = None,
) -> TrainingState:
    """The folds of ``start`` trained from its ``epochs_done`` to ``milestone`` epochs.

    ``model`` is a stacked model of ``start.folds`` members compiled by
    :func:`paperrepro.learning.stacked.compile_stacked` with ``steps_per_execution`` =
    n_train; it is only a workspace (every weight and Adam variable is set from ``start``).
    ``X`` (n, 4) m and ``Y_joint`` (n, 240) rad float32; ``train_idx`` (K, n_train) the
    folds' training rows. ``on_epoch(epoch, losses (K,))`` is called after each epoch. The
    epochs run in calls of at most :data:`CALL_EPOCHS`; after a call, ``checkpoints`` saves
    the state when one is due (how the epochs are cut into calls changes no bit).
    """
    from paperrepro.learning import stacked as st

    size, n_train = train_idx.shape
    st.set_stacked_weights(model, start.weights)
    st.set_adam_state(model, start.iterations, start.momentum, start.velocity)
    generators = [restored_generator(s) for s in start.rng_states]
    chunk = max(1, CHUNK_BYTES // (n_train * 4 * (4 + OUTPUTS) * size))
    losses = [start.loss_history]
    epoch = start.epochs_done
    while epoch < milestone:
        count = min(chunk, CALL_EPOCHS, milestone - epoch)
        rows = st.epoch_rows(train_idx, draw_orders(generators, count, n_train))
        losses.append(
            st.fit_rows(model, X, Y_joint, rows, n_train, initial_epoch=epoch, on_epoch=on_epoch)
        )
        epoch += count
        if checkpoints is not None and epoch < milestone and checkpoints.due():
            checkpoints.save(_trained(model, start, generators, losses))
    return _trained(model, start, generators, losses)


def _trained(model, start: TrainingState, generators, losses: list[np.ndarray]) -> TrainingState:
    """``start`` advanced to what ``model``, the Generators and the losses hold now."""
    from paperrepro.learning import stacked as st

    iterations, momentum, velocity = st.adam_state(model)
    return dataclasses.replace(
        start,
        weights=st.stacked_weights(model),
        momentum=momentum,
        velocity=velocity,
        iterations=iterations,
        rng_states=tuple(g.bit_generator.state for g in generators),
        loss_history=np.concatenate(losses),
    )


def evaluate_folds(
    state: TrainingState,
    X: np.ndarray,
    Y_joint: np.ndarray,
    rows: np.ndarray,
    groups: list[slice],
) -> np.ndarray:
    """Each fold's MSE (F,) rad^2 over its ``rows`` (F, m) of X (n, 4) and Y_joint (n, 240).

    Evaluated by the stacked model of each group of ``groups``, as trained.
    """
    from paperrepro.learning import stacked as st

    mse = np.zeros(state.folds)
    models = {}
    for group in groups:
        size = group.stop - group.start
        if size not in models:
            models[size] = st.stacked_model(size)
        st.set_stacked_weights(models[size], state.members(group).weights)
        idx = rows[group]
        pred = st.predict_members(models[size], X[idx.T])  # (m, K, 240)
        err = pred.astype(np.float64) - Y_joint[idx.T].astype(np.float64)
        mse[group] = np.mean(err**2, axis=(0, 2))
    return mse


def final_metrics(
    state: TrainingState, cfg: TrainConfig, member: int, train_mse: float, train_seconds: float
) -> dict:
    """The ``final`` record of ``metrics.json``: the final model's fit to every used cycle.

    ``train_mse`` rad^2 over all ``samples_used`` cycles; ``train_seconds`` its time in
    :func:`train_group`.
    """
    return {
        "member": member,
        "seed": member_seed(cfg.seed, state.settings.joint, member),
        "train_samples": state.settings.samples_used,
        "train_mse_rad2": float(train_mse),
        "train_rmse_rad": float(np.sqrt(train_mse)),
        "final_epoch_loss_rad2": float(state.loss_history[-1, 0]),
        "train_seconds": train_seconds,
    }


def _summary(values: np.ndarray) -> dict:
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def joint_metrics(
    state: TrainingState,
    cfg: TrainConfig,
    train_mse: np.ndarray,
    test_mse: np.ndarray,
    *,
    resumed_from: int,
    samples: int,
    max_members: int,
    train_seconds: float,
) -> dict:
    """The ``metrics.json`` record of a job that trained ``state`` from epoch ``resumed_from``.

    ``train_mse`` and ``test_mse`` (F,) rad^2 per fold; ``samples`` the cycles given before
    trimming; ``train_seconds`` the time inside :func:`train_group`. ``wall_seconds`` is left
    at 0 for :func:`write_outputs`.
    """
    joint, folds, n_used = state.settings.joint, state.fold_range, state.settings.samples_used
    test_samples = n_used // cfg.n_splits  # KFold of a multiple of n_splits: equal parts
    n_train = n_used - test_samples
    epochs = state.epochs_done - resumed_from
    member_steps = epochs * n_train * len(folds)
    stacked_steps = epochs * n_train * len(member_groups(len(folds), max_members))
    per_fold = []
    for k, f in enumerate(folds):
        per_fold.append(
            {
                "fold": f,
                "repeat": f // cfg.n_splits,
                "split": f % cfg.n_splits,
                "seed": member_seed(cfg.seed, joint, f),
                "train_mse_rad2": float(train_mse[k]),
                "train_rmse_rad": float(np.sqrt(train_mse[k])),
                "test_mse_rad2": float(test_mse[k]),
                "test_rmse_rad": float(np.sqrt(test_mse[k])),
                "final_epoch_loss_rad2": float(state.loss_history[-1, k]),
            }
        )
    return {
        "joint": joint,
        "joint_name": JOINT_NAMES[joint],
        "epochs": state.epochs_done,
        "epochs_resumed_from": resumed_from,
        "epochs_trained": epochs,
        "folds": per_fold,
        "train_mse_rad2": _summary(train_mse),
        "train_rmse_rad": _summary(np.sqrt(train_mse)),
        "test_mse_rad2": _summary(test_mse),
        "test_rmse_rad": _summary(np.sqrt(test_mse)),
        "std_ddof": 0,
        "samples": samples,
        "samples_used": n_used,
        "samples_trimmed": samples - n_used,
        "train_samples": n_train,
        "test_samples": test_samples,
        "n_splits": cfg.n_splits,
        "n_repeats": cfg.n_repeats,
        "random_state": cfg.random_state,
        "seed": cfg.seed,
        "learning_rate": cfg.learning_rate,
        "batch_size": cfg.batch_size,
        "backend": cfg.backend,
        "max_members": max_members,
        "wall_seconds": 0.0,
        "train_seconds": train_seconds,
        "steps_per_second": stacked_steps / train_seconds if epochs else 0.0,
        "member_steps_per_second": member_steps / train_seconds if epochs else 0.0,
        "us_per_member_step": train_seconds / member_steps * 1e6 if epochs else 0.0,
    }


# --------------------------------------------------------------------------- outputs


def _save_keras(model, path: Path) -> None:
    """``keras.saving.save_model`` atomically (a temporary ``.keras`` name, then rename).

    Keras' serialiser probes for TensorFlow (``tf.available``), so the first save imports
    TensorFlow even on the JAX backend (a few seconds, once per process).
    """
    import keras

    with atomic_path(path) as tmp:
        keras.saving.save_model(model, tmp)


def _loss_csv(history: np.ndarray) -> str:
    folds = history.shape[1]
    lines = ["epoch,mean," + ",".join(f"fold{f}" for f in range(folds))]
    for e, row in enumerate(history, start=1):
        lines.append(f"{e},{row.mean():.9g}," + ",".join(f"{v:.9g}" for v in row))
    return "\n".join(lines) + "\n"


def write_fold_models(out_dir: Path, state: TrainingState, first: int) -> None:
    """``fold{first + k}.keras`` for each fold k of ``state``, each written atomically.

    Each is a plain compiled Table-4 model with its fold's weights and Adam state
    (:func:`paperrepro.learning.stacked.member_model`), loadable with Keras alone.
    """
    for k in range(state.folds):
        _save_keras(_member_model(state, k), out_dir / f"fold{first + k}.keras")


def write_final_model(out_dir: Path, state: TrainingState) -> None:
    """``final_state.npz`` and ``final.keras`` (as a fold's file) of the one-member ``state``."""
    state.save(final_state_file(out_dir))
    _save_keras(_member_model(state, 0, FINAL_OPTIMIZER), out_dir / "final.keras")


def _member_model(state: TrainingState, k: int, optimizer_name: str | None = None):
    from paperrepro.learning import stacked as st

    return st.member_model(
        [state.weights[name][k] for name in WEIGHT_NAMES],
        state.iterations,
        {name: m[k] for name, m in state.momentum.items()},
        {name: v[k] for name, v in state.velocity.items()},
        state.settings.learning_rate,
        optimizer_name,
    )


def write_outputs(out_dir: Path, state: TrainingState, metrics: dict, started: float) -> dict:
    """Write ``state.npz`` and, last, ``metrics.json``, each atomically.

    ``started`` is the job's ``time.perf_counter()`` at its start: ``wall_seconds`` is
    measured just before ``metrics.json`` is written. Returns the metrics as written.
    """
    state.save(out_dir / "state.npz")
    metrics = {**metrics, "wall_seconds": time.perf_counter() - started}
    write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


# --------------------------------------------------------------------------- checkpoints


class Checkpoints:
    """States saved inside a milestone, so that a killed job resumes where it was.

    Every ``minutes`` (``train.checkpoint_minutes``; None: never) the group being trained
    saves its state, after a whole call of at most :data:`CALL_EPOCHS` epochs, to
    ``{folder}/checkpoint{a}-{b}.npz`` (its folds a..b), atomically; a group that reaches the
    milestone saves one too, so a job killed in a later group does not train it again. A
    rerun of the job resumes each group from its checkpoint if that continues the state the
    job starts from (same settings and folds, more epochs, the same loss history so far): the
    result equals an uninterrupted run's bit for bit, as resuming at a milestone does (same
    weights, Adam state and Generator states). Any other checkpoint is stale and ignored. The
    job removes its checkpoints once its outputs are written. They are no outputs of the
    workflow's rules, so Snakemake does not delete them before a rerun.
    """

    def __init__(self, folder: Path, minutes: float | None):
        self.folder = Path(folder)
        self.seconds = None if minutes is None else 60.0 * minutes
        self.last = time.monotonic()

    def path(self, folds: range) -> Path:
        return self.folder / f"checkpoint{folds.start}-{folds.stop - 1}.npz"

    def due(self) -> bool:
        return self.seconds is not None and time.monotonic() - self.last >= self.seconds

    def save(self, state: TrainingState) -> None:
        if self.seconds is None:
            return
        path = self.path(state.fold_range)
        state.save(path)
        self.last = time.monotonic()
        log.info(
            "checkpoint: folds %d-%d at epoch %d (%s)",
            state.first_fold,
            state.fold_range.stop - 1,
            state.epochs_done,
            path.name,
        )

    def resume(self, start: TrainingState, milestone: int) -> TrainingState:
        """The checkpoint of ``start``'s folds if it continues ``start``, else ``start``."""
        path = self.path(start.fold_range)
        if self.seconds is None or not path.is_file():
            return start
        try:
            saved = TrainingState.load(path)
        except TrainingError as exc:
            log.warning("ignoring checkpoint %s: %s", path.name, exc)
            return start
        continues = (
            saved.settings == start.settings
            and saved.fold_range == start.fold_range
            and start.epochs_done < saved.epochs_done <= milestone
            and np.array_equal(saved.loss_history[: start.epochs_done], start.loss_history)
        )
        if not continues:
            log.warning(
                "ignoring checkpoint %s: it does not continue the state at epoch %d",
                path.name,
                start.epochs_done,
            )
            return start
        log.info(
            "resuming folds %d-%d from checkpoint %s at epoch %d",
            saved.first_fold,
            saved.fold_range.stop - 1,
            path.name,
            saved.epochs_done,
        )
        return saved

    def clear(self) -> None:
        for path in self.folder.glob("checkpoint*.npz"):
            path.unlink(missing_ok=True)


# --------------------------------------------------------------------------- the jobs


PROGRESS_LINES = 20  # progress lines per group and milestone, besides the last epoch's
PROGRESS_SECONDS = 60.0  # and at least one a minute on long milestones


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


def _progress(
    joint: int, folds: range, start: int, milestone: int, n_train: int, name: str = ""
) -> OnEpoch:
    """Progress lines of one group: about 20 per milestone, the last epoch, one a minute.

    Each gives the epoch, the group's mean training loss, its member-steps per second since
    the group started (compilation included) and the time left at that rate.
    """
    every = max(1, milestone // PROGRESS_LINES)
    name = name or f"folds {folds.start}-{folds.stop - 1}"
    members = len(folds)
    t0 = time.perf_counter()
    last = t0

    def report(epoch: int, losses: np.ndarray) -> None:
        nonlocal last
        now = time.perf_counter()
        if epoch % every and epoch != milestone and now - last < PROGRESS_SECONDS:
            return
        last = now
        elapsed = max(now - t0, 1e-9)
        rate = (epoch - start) * n_train * members / elapsed
        left = elapsed / (epoch - start) * (milestone - epoch)
        log.info(
            "joint %d %s: epoch %d/%d train loss %.4e rad^2 (%s member-steps/s, %s left)",
            joint,
            name,
            epoch,
            milestone,
            losses.mean(),
            f"{rate:,.0f}",
            _duration(left),
        )

    return report


def _clean_temporaries(folder: Path, names: list[str]) -> None:
    """Remove the temporary files a killed writer of ``names`` in ``folder`` left behind."""
    for name in names:
        for leftover in folder.glob(f".{name}.*.tmp*"):
            if leftover.is_file():
                leftover.unlink(missing_ok=True)


def train_folds(
    X: np.ndarray,
    Y_joint: np.ndarray,
    joint: int,
    cfg: TrainConfig,
    milestone: int,
    previous_state: str | os.PathLike[str] | None,
    chunk_dir: str | os.PathLike[str],
    *,
    folds: range | None = None,
    models_dir: str | os.PathLike[str] | None = None,
    threads: int = 1,
    max_members: int = DEFAULT_MAX_MEMBERS,
    folds_file: str | os.PathLike[str] | None = None,
) -> dict:
    """Train the RepeatedKFold folds ``folds`` (default: all) of joint ``joint`` to ``milestone``.

    One training job of the workflow: a chunk of a joint's folds (``train.folds_per_job``).
    ``X`` (n, 4) m and ``Y_joint`` (n, 240) rad are the cycles and this joint's targets;
    ``previous_state`` is the chunk's ``state.npz`` (or its folder) at the previous
    milestone, or None to start from scratch. Writes ``fold{f}.keras`` of every fold f of
    the chunk into ``models_dir`` (default: the parent of ``chunk_dir``, the milestone's
    folder), then ``state.npz`` and, last, ``metrics.json`` (the chunk's record, which
    :func:`gather_joint` joins) into ``chunk_dir``. Every fold's result is the same whatever
    the chunks (its seeds and rows depend on its index alone). Inside the milestone the
    state is saved every ``train.checkpoint_minutes`` (:class:`Checkpoints`) and a rerun
    resumes from it. Progress goes to this module's logger at INFO (about 20 lines per
    group, the last epoch and at least one a minute, each with member-steps/s and the time
    left). ``threads`` sizes the backend's thread pools if Keras is not imported yet (see
    :func:`paperrepro.learning.backend.configure`); ``max_members`` caps the members of one
    stacked model (larger groups leave the CPU caches; the grouping does not change any
    member's result). ``folds_file``: the rows of every fold as
    :func:`~paperrepro.learning.folds.save_folds` wrote them (the workflow's ``folds`` rule),
    checked against the cycles and settings; None computes them here. Returns the chunk's
    metrics.
    """
    started = time.perf_counter()
    _check_job(joint, milestone, cfg, max_members)
    joint, milestone, samples = int(joint), int(milestone), len(X)
    X, Y_joint = used_cycles(X, Y_joint, cfg.n_splits)
    if folds_file is None:
        all_train, all_test = fold_indices(len(X), cfg)
    else:
        all_train, all_test = load_folds(folds_file, len(X), cfg)
    folds = range(len(all_train)) if folds is None else folds
    if not (len(folds) and 0 <= folds.start and folds.stop <= len(all_train) and folds.step == 1):
        raise TrainingError(
            f"folds {folds}: expected consecutive folds within the joint's {len(all_train)}"
        )
    backend = _keras_backend(cfg, threads)
    from paperrepro.learning import stacked as st

    chunk_dir = Path(chunk_dir)
    models_dir = chunk_dir.parent if models_dir is None else Path(models_dir)
    chunk_dir.mkdir(parents=True, exist_ok=True)
    models_dir.mkdir(parents=True, exist_ok=True)
    (chunk_dir / "metrics.json").unlink(missing_ok=True)  # a previous job's completion marker
    _clean_temporaries(chunk_dir, ["state.npz", "metrics.json", "checkpoint*.npz"])
    _clean_temporaries(models_dir, [f"fold{f}.keras" for f in folds])
    train_idx, test_idx = all_train[folds.start : folds.stop], all_test[folds.start : folds.stop]
    n_train = train_idx.shape[1]
    groups = member_groups(len(folds), max_members)
    settings = state_settings(joint, cfg, X, Y_joint)
    state = start_state(previous_state, settings, milestone, folds)
    checkpoints = Checkpoints(chunk_dir, cfg.checkpoint_minutes)
    log.info(
        "joint %d (%s): folds %d-%d of %d, %d samples each, epochs %d -> %d, backend %s, "
        "%d of %d cycles used",
        joint,
        JOINT_NAMES[joint],
        folds.start,
        folds.stop - 1,
        len(all_train),
        n_train,
        state.epochs_done,
        milestone,
        backend,
        len(X),
        samples,
    )
    models, parts, train_seconds = {}, [], 0.0
    for group in groups:
        size = group.stop - group.start
        if size not in models:
            models[size] = st.compile_stacked(st.stacked_model(size), cfg.learning_rate, n_train)
        start = checkpoints.resume(state.members(group), milestone)
        report = _progress(joint, start.fold_range, start.epochs_done, milestone, n_train)
        t0 = time.perf_counter()
        part = train_group(
            models[size], start, X, Y_joint, train_idx[group], milestone, report, checkpoints
        )
        train_seconds += time.perf_counter() - t0
        parts.append(part)
        if len(groups) > 1:
            checkpoints.save(part)  # at the milestone: a rerun need not train it again
        # Each group's fold models before the next group's training, as ever.
        write_fold_models(models_dir, part, part.first_fold)
    final = TrainingState.join(parts)
    metrics = joint_metrics(
        final,
        cfg,
        evaluate_folds(final, X, Y_joint, train_idx, groups),
        evaluate_folds(final, X, Y_joint, test_idx, groups),
        resumed_from=state.epochs_done,
        samples=samples,
        max_members=max_members,
        train_seconds=train_seconds,
    )
    metrics = write_outputs(chunk_dir, final, metrics, started)
    checkpoints.clear()
    log.info(
        "joint %d folds %d-%d: %d epochs done, test RMSE %.4e +- %.1e rad; trained at %s "
        "member-steps/s (%.2f us each)",
        joint,
        folds.start,
        folds.stop - 1,
        milestone,
        metrics["test_rmse_rad"]["mean"],
        metrics["test_rmse_rad"]["std"],
        f"{metrics['member_steps_per_second']:,.0f}",
        metrics["us_per_member_step"],
    )
    return metrics


def train_final(
    X: np.ndarray,
    Y_joint: np.ndarray,
    joint: int,
    cfg: TrainConfig,
    milestone: int,
    previous: str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str],
    *,
    threads: int = 1,
) -> dict:
    """Train joint ``joint``'s final model (``train.final_model``) to ``milestone`` epochs.

    Fitted on every used cycle, after a k-fold evaluation's usual practice; resumed from the
    ``final_state.npz`` beside ``previous`` (the previous milestone's folder), or fresh.
    Writes ``final_state.npz``, ``final.keras`` and, last, ``final.json`` (its ``final``
    record of ``metrics.json``) into ``out_dir``, checkpointing as :func:`train_folds`.
    """
    _check_job(joint, milestone, cfg, DEFAULT_MAX_MEMBERS)
    joint, milestone = int(joint), int(milestone)
    X, Y_joint = used_cycles(X, Y_joint, cfg.n_splits)
    _keras_backend(cfg, threads)
    from paperrepro.learning import stacked as st

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "final.json").unlink(missing_ok=True)
    _clean_temporaries(out_dir, ["final_state.npz", "final.keras", "final.json", "checkpoint*.npz"])
    settings = state_settings(joint, cfg, X, Y_joint)
    member = cfg.n_splits * cfg.n_repeats
    start = start_final_state(previous, settings, milestone, member)
    checkpoints = Checkpoints(out_dir, cfg.checkpoint_minutes)  # checkpoint{F}-{F}.npz
    start = checkpoints.resume(start, milestone)
    rows = np.arange(len(X))[None]  # (1, n_used): one member, every cycle
    model = st.compile_stacked(st.stacked_model(1), cfg.learning_rate, len(X), FINAL_OPTIMIZER)
    report = _progress(
        joint,
        start.fold_range,
        start.epochs_done,
        milestone,
        len(X),
        f"final model (member {member})",
    )
    t0 = time.perf_counter()
    state = train_group(model, start, X, Y_joint, rows, milestone, report, checkpoints)
    seconds = time.perf_counter() - t0
    write_final_model(out_dir, state)
    mse = evaluate_folds(state, X, Y_joint, rows, [slice(0, 1)])[0]
    record = final_metrics(state, cfg, member, mse, seconds)
    write_text(out_dir / "final.json", json.dumps(record, indent=2) + "\n")
    checkpoints.clear()
    return record


def gather_joint(
    out_dir: str | os.PathLike[str],
    chunk_dirs: list[str | os.PathLike[str]],
    final: str | os.PathLike[str] | None = None,
) -> dict:
    """Join a joint's chunks at one milestone into its ``metrics.json`` and ``loss.csv``.

    ``chunk_dirs`` hold each chunk's ``metrics.json`` and ``state.npz`` (:func:`train_folds`),
    in any order; together they must be the joint's folds 0..F-1, each once, all at the same
    epochs. ``final`` is the final model's ``final.json`` (:func:`train_final`), or None
    (then a stale ``final.keras``, ``final_state.npz`` and ``final.json`` in ``out_dir`` are
    removed, which these metrics would not describe). The record is a chunk's with the folds
    of all, their means and standard deviations over all folds, the times summed, and
    ``chunks`` (each chunk's folds and times). Raises :class:`TrainingError` (one line) for a
    missing or inconsistent chunk.
    """
    out_dir = Path(out_dir)
    records, histories = [], []
    for folder in map(Path, chunk_dirs):
        path = folder / "metrics.json"
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise TrainingError(f"{path}: no chunk metrics ({exc}): run its training job") from None
        state = TrainingState.load(folder)
        first = record["folds"][0]["fold"]
        if state.fold_range != range(first, first + len(record["folds"])):
            raise TrainingError(
                f"{folder}: state of folds {state.fold_range} beside metrics of folds from "
                f"{first}: expected one job's outputs"
            )
        records.append(record)
        histories.append(state)
    order = np.argsort([r["folds"][0]["fold"] for r in records])
    records = [records[k] for k in order]
    histories = [histories[k] for k in order]
    folds = [f for r in records for f in r["folds"]]
    if [f["fold"] for f in folds] != list(range(len(folds))):
        raise TrainingError(
            f"{out_dir}: chunks hold folds {[f['fold'] for f in folds]}: expected each of "
            f"0..{len(folds) - 1} once"
        )
    fixed = {k: v for k, v in records[0].items() if k not in _PER_CHUNK}
    for record in records[1:]:
        differs = [k for k, v in fixed.items() if record.get(k) != v]
        if differs:
            raise TrainingError(
                f"{out_dir}: chunks differ in {differs}: expected one joint and milestone"
            )
    values = {k: np.array([f[k] for f in folds]) for k in ("train_mse_rad2", "test_mse_rad2")}
    train_seconds = sum(r["train_seconds"] for r in records)
    member_steps = sum(r["member_steps_per_second"] * r["train_seconds"] for r in records)
    stacked_steps = sum(r["steps_per_second"] * r["train_seconds"] for r in records)
    metrics = {
        **fixed,
        "folds": folds,
        "train_mse_rad2": _summary(values["train_mse_rad2"]),
        "train_rmse_rad": _summary(np.sqrt(values["train_mse_rad2"])),
        "test_mse_rad2": _summary(values["test_mse_rad2"]),
        "test_rmse_rad": _summary(np.sqrt(values["test_mse_rad2"])),
        "wall_seconds": sum(r["wall_seconds"] for r in records),
        "train_seconds": train_seconds,
        "steps_per_second": stacked_steps / train_seconds if train_seconds else 0.0,
        "member_steps_per_second": member_steps / train_seconds if train_seconds else 0.0,
        "us_per_member_step": train_seconds / member_steps * 1e6 if member_steps else 0.0,
        "chunks": [
            {
                "folds": [r["folds"][0]["fold"], r["folds"][-1]["fold"]],
                "wall_seconds": r["wall_seconds"],
                "train_seconds": r["train_seconds"],
            }
            for r in records
        ],
    }
    if final is not None:
        path = Path(final)
        try:
            metrics["final"] = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise TrainingError(f"{path}: no final model record ({exc})") from None
    else:
        for name in ("final.keras", "final_state.npz", "final.json"):
            (out_dir / name).unlink(missing_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    history = np.concatenate([h.loss_history for h in histories], axis=1)
    write_text(out_dir / "loss.csv", _loss_csv(history))
    write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


# What differs from chunk to chunk of one joint and milestone (gather_joint sums or joins it).
_PER_CHUNK = {
    "folds",
    "train_mse_rad2",
    "train_rmse_rad",
    "test_mse_rad2",
    "test_rmse_rad",
    "wall_seconds",
    "train_seconds",
    "steps_per_second",
    "member_steps_per_second",
    "us_per_member_step",
}


def train_joint(
    X: np.ndarray,
    Y_joint: np.ndarray,
    joint: int,
    cfg: TrainConfig,
    milestone: int,
    previous: str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str],
    *,
    threads: int = 1,
    max_members: int = DEFAULT_MAX_MEMBERS,
) -> dict:
    """Every job of joint ``joint`` at ``milestone`` in this process, as the workflow lays
    them out in ``out_dir`` (the milestone's folder): each chunk of ``train.folds_per_job``
    folds (:func:`train_folds`, into ``out_dir/folds{a}-{b}/``, resumed from the same
    chunk's folder under ``previous``, the previous milestone's folder, or fresh if None),
    the final model if ``train.final_model`` (:func:`train_final`), then
    :func:`gather_joint`. Returns the joint's metrics.
    """
    out_dir = Path(out_dir)
    if cfg.final_model and previous is not None:
        previous_final_state(previous)  # refused before any training
    chunk_dirs = []
    for chunk in fold_chunks(cfg.n_splits * cfg.n_repeats, cfg.folds_per_job):
        chunk_dirs.append(out_dir / chunk_name(chunk))
        train_folds(
            X,
            Y_joint,
            joint,
            cfg,
            milestone,
            None if previous is None else Path(previous) / chunk_name(chunk),
            chunk_dirs[-1],
            folds=chunk,
            models_dir=out_dir,
            threads=threads,
            max_members=max_members,
        )
    final = None
    if cfg.final_model:
        train_final(X, Y_joint, joint, cfg, milestone, previous, out_dir, threads=threads)
        final = out_dir / "final.json"
    return gather_joint(out_dir, chunk_dirs, final)


__all__ = [
    "CALL_EPOCHS",
    "DEFAULT_MAX_MEMBERS",
    "Checkpoints",
    "TrainingError",
    "evaluate_folds",
    "final_metrics",
    "gather_joint",
    "joint_metrics",
    "load_joint",
    "start_final_state",
    "start_state",
    "state_settings",
    "train_final",
    "train_folds",
    "train_group",
    "train_joint",
    "used_cycles",
    "write_final_model",
    "write_fold_models",
    "write_outputs",
]
