"""Train the RepeatedKFold models of one joint up to one epoch milestone, resumably.

One job = one joint j and one milestone E (``results/{exp}/models/joint{j}/epochs{E}/``).
The dataset's cycles are split by ``RepeatedKFold(n_splits, n_repeats, random_state)``;
fold f (f = repeat * n_splits + split) is one member of the stacked model of
:mod:`paperrepro.learning.stacked`: a Table-4 MLP initialised by ``table4_model(seed_f)``,
trained with batch size 1 on its own training part in its own per-epoch order and evaluated
on its held-out part. Milestone E resumes from the state saved at the previous milestone, so
the sweep 10, 50 costs 50 epochs, not 60, and E = 50 equals an uninterrupted 50-epoch run.

Trimming: when the number of cycles n is not a multiple of ``n_splits`` the folds would
have unequal training sizes, and every member of one stacked model must take the same
number of steps; so the last ``n % n_splits`` cycles are dropped before splitting (their
count is ``samples_trimmed`` in ``metrics.json``). The paper's 2508 cycles and 4 folds need
no trimming.

Seeds (all derived from ``train.seed``, the joint and the fold, never from the grouping;
:mod:`paperrepro.learning.folds`): fold f of joint j is initialised by
``table4_model(member_seed(seed, j, f))`` and draws its epoch orders from its own ``numpy``
Generator, whose state is saved, so a resumed run draws the same orders as an uninterrupted
one.

The final model (``train.final_model``, served by ``eval.fold_rule=all``): after the folds,
one more member per joint, fitted on every used cycle with nothing held out, the usual Keras
practice after a k-fold evaluation. It is member F of the joint (F = the number of folds)
for its seeds, ``table4_model(member_seed(seed, j, F))`` and its own order Generator, and
trains for the same E epochs with the same optimiser and batch size 1, resuming from the
previous milestone's ``final_state.npz`` like the folds. It takes n_used steps per epoch
where a fold takes n_train, so it is a stacked model of its own; it is trained after every
fold has been trained and saved, so the folds' outputs do not depend on it (they are the
same bit for bit with the final model on or off). A stacked model of one member is lowered
by XLA otherwise than one of several, so the final model agrees with a plain Keras fit to
about a float32 ulp per step, not bit for bit as the folds do (so would a fold trained with
``max_members=1``); it is still deterministic, and resuming equals an uninterrupted run.

The pieces: :func:`start_state` (fresh, or the previous milestone's
:class:`~paperrepro.learning.state.TrainingState`, checked), :func:`train_group` (one stacked
model's folds from their state to the milestone, no files), :func:`evaluate_folds` (train
and test MSE of every fold), :func:`joint_metrics` and, at the edge,
:func:`write_fold_models` and :func:`write_outputs`; :func:`train_joint` runs them in order.

Outputs of a job (each written to a temporary name and renamed; ``metrics.json`` last, so
its presence marks a complete job, and a stale one is removed first):

- ``fold{f}.keras``: fold f as a plain compiled Table-4 model with its trained weights and
  Adam state, loadable with ``keras.saving.load_model`` alone;
- ``loss.csv``: epoch 1..E, the mean over folds and each fold's mean training loss of that
  epoch (the MSE over the epoch's samples before each update, rad^2);
- ``state.npz``: everything to resume (:class:`~paperrepro.learning.state.TrainingState`);
- with ``train.final_model``: ``final.keras`` (the final model, as a fold's file) and
  ``final_state.npz`` (its state, one member; its loss history is there);
- ``metrics.json``: per fold the train and test MSE (rad^2) and RMSE (rad) of the trained
  model, their mean and standard deviation over folds (ddof 0), the epochs, the trimming,
  the backend and the timing (``wall_seconds`` of the whole call; ``train_seconds`` inside
  ``fit``, XLA compilation included, from which the step rates are computed); with
  ``train.final_model`` also ``final``: the final model's member, seed, train MSE (rad^2)
  and RMSE (rad) over every used cycle (no test figure: none is held out), last epoch's
  loss and ``train_seconds`` (not counted in the folds' step rates).

Determinism: the same data, config and seed give bit-identical weights (XLA on CPU with a
fixed thread count). Import of Keras is deferred until :func:`train_joint` runs, so a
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
from paperrepro.learning.dataset import Dataset, DatasetError
from paperrepro.learning.folds import (
    draw_orders,
    fold_indices,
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
    previous: str | os.PathLike[str] | None, settings: StateSettings, milestone: int, folds: int
) -> TrainingState:
    """Epoch 0 of ``folds`` folds, or the state at ``previous`` checked to continue to milestone.

    Raises :class:`TrainingError` (one line naming the file) for a missing, unreadable or
    foreign state, or one already at ``milestone``.
    """
    if previous is not None:
        path = state_file(previous)
        state = TrainingState.load(path)
        state.check_continues(settings, milestone, path)
        if state.folds != folds:
            raise TrainingError(f"{path}: state has {state.folds} folds, expected {folds}")
        return state
    return _fresh_state(settings, range(folds))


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
    path = final_state_file(previous)
    if not path.is_file():
        raise TrainingError(
            f"{path}: no final model state: expected the final_state.npz of the previous "
            "milestone, trained with train.final_model=true"
        )
    state = TrainingState.load(path)
    state.check_continues(settings, milestone, path)
    if state.folds != 1:
        raise TrainingError(f"{path}: state has {state.folds} members, expected 1")
    return state


def _fresh_state(settings: StateSettings, members: range) -> TrainingState:
    """Epoch 0 of ``members``: Table-4 initial weights and order Generators by member."""
    from paperrepro.learning import stacked as st

    seed, joint = settings.seed, settings.joint
    model = st.initial_stacked([member_seed(seed, joint, f) for f in members])
    generators = [order_generator(seed, joint, f) for f in members]
    return TrainingState.fresh(
        settings, st.stacked_weights(model), [g.bit_generator.state for g in generators]
    )


def train_group(
    model,
    start: TrainingState,
    X: np.ndarray,
    Y_joint: np.ndarray,
    train_idx: np.ndarray,
    milestone: int,
    on_epoch: OnEpoch | None = None,
) -> TrainingState:
    """The folds of ``start`` trained from its ``epochs_done`` to ``milestone`` epochs.

    ``model`` is a stacked model of ``start.folds`` members compiled by
    :func:`paperrepro.learning.stacked.compile_stacked` with ``steps_per_execution`` =
    n_train; it is only a workspace (every weight and Adam variable is set from ``start``).
    ``X`` (n, 4) m and ``Y_joint`` (n, 240) rad float32; ``train_idx`` (K, n_train) the
    folds' training rows. ``on_epoch(epoch, losses (K,))`` is called after each epoch.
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
        count = min(chunk, milestone - epoch)
        rows = st.epoch_rows(train_idx, draw_orders(generators, count, n_train))
        losses.append(
            st.fit_rows(model, X, Y_joint, rows, n_train, initial_epoch=epoch, on_epoch=on_epoch)
        )
        epoch += count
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
    joint, folds, n_used = state.settings.joint, state.folds, state.settings.samples_used
    test_samples = n_used // cfg.n_splits  # KFold of a multiple of n_splits: equal parts
    n_train = n_used - test_samples
    epochs = state.epochs_done - resumed_from
    member_steps = epochs * n_train * folds
    stacked_steps = epochs * n_train * len(member_groups(folds, max_members))
    per_fold = []
    for f in range(folds):
        per_fold.append(
            {
                "fold": f,
                "repeat": f // cfg.n_splits,
                "split": f % cfg.n_splits,
                "seed": member_seed(cfg.seed, joint, f),
                "train_mse_rad2": float(train_mse[f]),
                "train_rmse_rad": float(np.sqrt(train_mse[f])),
                "test_mse_rad2": float(test_mse[f]),
                "test_rmse_rad": float(np.sqrt(test_mse[f])),
                "final_epoch_loss_rad2": float(state.loss_history[-1, f]),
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


def _clean_stale(out_dir: Path, final_model: bool) -> None:
    """Remove a previous job's completion marker and any temporary files left by a kill.

    Without ``final_model`` also a previous job's final model, which this job's metrics
    would not describe.
    """
    (out_dir / "metrics.json").unlink(missing_ok=True)
    if not final_model:
        (out_dir / "final.keras").unlink(missing_ok=True)
        (out_dir / "final_state.npz").unlink(missing_ok=True)
    for leftover in out_dir.glob(".*.tmp*"):
        if leftover.is_file():
            leftover.unlink(missing_ok=True)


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
    """Write ``state.npz``, ``loss.csv`` and, last, ``metrics.json``, each atomically.

    ``started`` is the job's ``time.perf_counter()`` at its start: ``wall_seconds`` is
    measured just before ``metrics.json`` is written. Returns the metrics as written.
    """
    state.save(out_dir / "state.npz")
    write_text(out_dir / "loss.csv", _loss_csv(state.loss_history))
    metrics = {**metrics, "wall_seconds": time.perf_counter() - started}
    write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


# --------------------------------------------------------------------------- the job


PROGRESS_LINES = 20  # progress lines per group and milestone, besides the last epoch's
PROGRESS_SECONDS = 60.0  # and at least one a minute on long milestones


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


def _progress(
    joint: int, group: slice, start: int, milestone: int, n_train: int, name: str = ""
) -> OnEpoch:
    """Progress lines of one group: about 20 per milestone, the last epoch, one a minute.

    Each gives the epoch, the group's mean training loss, its member-steps per second since
    the group started (compilation included) and the time left at that rate.
    """
    every = max(1, milestone // PROGRESS_LINES)
    name = name or f"folds {group.start}-{group.stop - 1}"
    members = group.stop - group.start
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


def train_joint(
    X: np.ndarray,
    Y_joint: np.ndarray,
    joint: int,
    cfg: TrainConfig,
    milestone: int,
    previous_state: str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str],
    *,
    threads: int = 1,
    max_members: int = DEFAULT_MAX_MEMBERS,
) -> dict:
    """Train every RepeatedKFold fold of joint ``joint`` up to ``milestone`` epochs.

    ``X`` (n, 4) m and ``Y_joint`` (n, 240) rad are the cycles and this joint's targets;
    ``previous_state`` is the ``state.npz`` (or its folder) of the previous milestone, or
    None to start from scratch; outputs go to ``out_dir`` (see the module docstring).
    Progress goes to this module's logger at INFO (about 20 lines per group, the last epoch
    and at least one a minute, each with member-steps/s and the time left; the last line
    gives the folds' member-steps/s of the milestone). ``threads`` sizes the backend's
    thread pools if Keras is not imported yet (see
    :func:`paperrepro.learning.backend.configure`); ``max_members`` caps the members of one
    stacked model (larger groups leave the CPU caches; the grouping does not change any
    member's result). Returns the metrics also written to ``metrics.json``.
    """
    started = time.perf_counter()
    _check_job(joint, milestone, cfg, max_members)
    joint, milestone, samples = int(joint), int(milestone), len(X)
    X, Y_joint = used_cycles(X, Y_joint, cfg.n_splits)
    backend = _keras_backend(cfg, threads)
    from paperrepro.learning import stacked as st

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _clean_stale(out_dir, cfg.final_model)
    train_idx, test_idx = fold_indices(len(X), cfg)
    (n_folds, n_train), groups = train_idx.shape, member_groups(len(train_idx), max_members)
    settings = state_settings(joint, cfg, X, Y_joint)
    state = start_state(previous_state, settings, milestone, n_folds)
    # Checked before any training, so a missing final state stops the job at once; built
    # after the folds (below), so their Keras objects are made in the same order as without.
    resumed_final = None
    if cfg.final_model and previous_state is not None:
        resumed_final = start_final_state(previous_state, settings, milestone, n_folds)
    log.info(
        "joint %d (%s): %d folds x %d samples, epochs %d -> %d, backend %s, %d of %d cycles used",
        joint,
        JOINT_NAMES[joint],
        n_folds,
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
        report = _progress(joint, group, state.epochs_done, milestone, n_train)
        t0 = time.perf_counter()
        parts.append(
            train_group(
                models[size], state.members(group), X, Y_joint, train_idx[group], milestone, report
            )
        )
        train_seconds += time.perf_counter() - t0
        # Each group's fold models before the next group: the Keras objects are made in the
        # same order as ever, so their auto-numbered optimizer names ("adam_3") stay the same.
        write_fold_models(out_dir, parts[-1], group.start)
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
    if cfg.final_model:
        metrics["final"] = _train_final(
            X,
            Y_joint,
            cfg,
            resumed_final or start_final_state(None, settings, milestone, n_folds),
            milestone,
            out_dir,
        )
    metrics = write_outputs(out_dir, final, metrics, started)
    log.info(
        "joint %d: %d epochs done, test RMSE %.4e +- %.1e rad; folds trained at %s "
        "member-steps/s (%.2f us each)",
        joint,
        milestone,
        metrics["test_rmse_rad"]["mean"],
        metrics["test_rmse_rad"]["std"],
        f"{metrics['member_steps_per_second']:,.0f}",
        metrics["us_per_member_step"],
    )
    return metrics


def _train_final(
    X: np.ndarray,
    Y_joint: np.ndarray,
    cfg: TrainConfig,
    start: TrainingState,
    milestone: int,
    out_dir: Path,
) -> dict:
    """Train the final model on every row of X, write its files; its ``final`` record."""
    from paperrepro.learning import stacked as st

    member, joint = start.settings.n_splits * start.settings.n_repeats, start.settings.joint
    rows = np.arange(len(X))[None]  # (1, n_used): one member, every cycle
    model = st.compile_stacked(st.stacked_model(1), cfg.learning_rate, len(X), FINAL_OPTIMIZER)
    group = slice(member, member + 1)
    report = _progress(
        joint, group, start.epochs_done, milestone, len(X), f"final model (member {member})"
    )
    t0 = time.perf_counter()
    state = train_group(model, start, X, Y_joint, rows, milestone, report)
    seconds = time.perf_counter() - t0
    write_final_model(out_dir, state)
    mse = evaluate_folds(state, X, Y_joint, rows, [slice(0, 1)])[0]
    return final_metrics(state, cfg, member, mse, seconds)


__all__ = [
    "DEFAULT_MAX_MEMBERS",
    "TrainingError",
    "evaluate_folds",
    "final_metrics",
    "joint_metrics",
    "load_joint",
    "start_final_state",
    "start_state",
    "state_settings",
    "train_group",
    "train_joint",
    "used_cycles",
    "write_final_model",
    "write_fold_models",
    "write_outputs",
]
