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

Seeds (all derived from ``train.seed``, the joint and the fold, never from the grouping):
fold f of joint j is initialised by ``table4_model(member_seed(seed, j, f))`` and draws its
epoch orders from its own ``numpy`` Generator (PCG64 of ``SeedSequence(seed, (j, f, 1))``),
whose state is saved, so a resumed run draws the same orders as an uninterrupted one.

Outputs of a job (each written to a temporary name and renamed; ``metrics.json`` last, so
its presence marks a complete job, and a stale one is removed first):

- ``fold{f}.keras``: fold f as a plain compiled Table-4 model with its trained weights and
  Adam state, loadable with ``keras.saving.load_model`` alone;
- ``loss.csv``: epoch 1..E, the mean over folds and each fold's mean training loss of that
  epoch (the MSE over the epoch's samples before each update, rad^2);
- ``state.npz``: everything to resume (stacked weights, Adam moments and step count, each
  fold's Generator state, epochs done, loss history, and the settings they belong to);
- ``metrics.json``: per fold the train and test MSE (rad^2) and RMSE (rad) of the trained
  model, their mean and standard deviation over folds (ddof 0), the epochs, the trimming,
  the backend and the timing (``wall_seconds`` of the whole call; ``train_seconds`` inside
  ``fit``, XLA compilation included, from which the step rates are computed).

Determinism: the same data, config and seed give bit-identical weights (XLA on CPU with a
fixed thread count). Import of Keras is deferred until :func:`train_joint` runs, so a
caller can first call :func:`paperrepro.learning.backend.configure`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from paperrepro.config import TrainConfig
from paperrepro.io import atomic_write, load_npz, save_npz, write_text
from paperrepro.learning.dataset import DatasetError, load_dataset
from paperrepro.robot.model import JOINT_NAMES, N_JOINTS

STATE_FORMAT = "paperrepro.stacked-state/1"
DEFAULT_MAX_MEMBERS = 4  # members per stacked model: the fastest in benchmarks/train_step.py
CHUNK_BYTES = 64 * 2**20  # the epochs laid out for one fit call stay below this
OUTPUTS = 240
# The settings a saved state belongs to: resuming with any other value is an error.
STATE_KEYS = (
    "joint",
    "backend",
    "batch_size",
    "learning_rate",
    "n_splits",
    "n_repeats",
    "random_state",
    "seed",
    "samples_used",
    "data_sha256",
)


class TrainingError(ValueError):
    """A training input (state, settings) that cannot be used (one-line message)."""


# --------------------------------------------------------------------------- data and folds


def load_joint(path: str | os.PathLike[str], joint: int) -> tuple[np.ndarray, np.ndarray]:
    """``cycles.npz`` -> X (n, 4) m and joint ``joint``'s targets Y (n, 240) rad.

    Raises :class:`DatasetError` (one line naming the file) if it is missing or unreadable.
    """
    _check_joint(joint)
    X, Y = load_dataset(path)
    return X, Y[:, :, joint]


def _check_joint(joint: int) -> None:
    if isinstance(joint, bool) or not isinstance(joint, int | np.integer):
        raise TrainingError(f"joint={joint!r}: expected an integer in 0..{N_JOINTS - 1}")
    if not 0 <= joint < N_JOINTS:
        raise TrainingError(f"joint={joint}: expected an integer in 0..{N_JOINTS - 1}")


def trimmed_size(n: int, n_splits: int) -> int:
    """The number of cycles kept: the largest multiple of ``n_splits`` not above ``n``."""
    return n - n % n_splits


def fold_indices(n_used: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """RepeatedKFold over ``n_used`` cycles: train (F, n_train) and test (F, n_test) rows.

    Fold f = repeat * n_splits + split, in the order ``RepeatedKFold.split`` yields them.
    """
    from sklearn.model_selection import RepeatedKFold

    splitter = RepeatedKFold(
        n_splits=cfg.n_splits, n_repeats=cfg.n_repeats, random_state=cfg.random_state
    )
    pairs = list(splitter.split(np.arange(n_used)))
    return np.stack([tr for tr, _ in pairs]), np.stack([te for _, te in pairs])


def member_seed(seed: int, joint: int, fold: int) -> int:
    """The ``table4_model`` seed of fold ``fold`` of joint ``joint`` (in [0, 2^31))."""
    words = np.random.SeedSequence(int(seed), spawn_key=(int(joint), int(fold), 0))
    return int(words.generate_state(1)[0]) & 0x7FFFFFFF


def order_generator(seed: int, joint: int, fold: int) -> np.random.Generator:
    """The fresh Generator of fold ``fold``'s per-epoch sample orders."""
    sequence = np.random.SeedSequence(int(seed), spawn_key=(int(joint), int(fold), 1))
    return np.random.Generator(np.random.PCG64(sequence))


def draw_orders(generators: list[np.random.Generator], epochs: int, n_train: int) -> np.ndarray:
    """The next ``epochs`` permutations of each member: (epochs, K, n_train), advancing them."""
    orders = np.empty((epochs, len(generators), n_train), dtype=np.int64)
    for k, rng in enumerate(generators):
        for e in range(epochs):
            orders[e, k] = rng.permutation(n_train)
    return orders


def _fingerprint(X: np.ndarray, Y: np.ndarray) -> str:
    digest = hashlib.sha256()
    for a in (X, Y):
        a = np.ascontiguousarray(a, dtype=np.float32)
        digest.update(str(a.shape).encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


# --------------------------------------------------------------------------- state


def _fresh_state(seeds: list[int], generators: list[np.random.Generator]) -> dict:
    """Epoch 0: members ``table4_model(seed)``, zero Adam moments, fresh Generators."""
    from paperrepro.learning import stacked as st

    model = st.initial_stacked(seeds)
    weights = st.stacked_weights(model)
    arrays = dict(weights)
    for name, w in weights.items():
        arrays[f"m_{name}"] = np.zeros_like(w)
        arrays[f"v_{name}"] = np.zeros_like(w)
    arrays["iterations"] = np.asarray(0, dtype=np.int64)
    return {
        "arrays": arrays,
        "rng_states": [g.bit_generator.state for g in generators],
        "epochs_done": 0,
        "loss_history": np.zeros((0, len(seeds))),
    }


def load_state(path: str | os.PathLike[str], expected: dict, milestone: int) -> dict:
    """Read a ``state.npz`` (or the folder holding one) and check it belongs to ``expected``.

    Raises :class:`TrainingError` (one line naming the file) if it is missing, unreadable,
    written for other settings or already at or past ``milestone``.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "state.npz"
    raw = load_npz(
        path, TrainingError, "training state", " (expected the state.npz of the previous milestone)"
    )
    try:
        if str(raw.pop("format")) != STATE_FORMAT:
            raise ValueError(f"format is not {STATE_FORMAT}")
        meta = json.loads(str(raw.pop("meta")))
        history = raw.pop("loss_history")
    except (ValueError, KeyError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else ""
        raise TrainingError(
            f"{path}: not a readable training state ({type(exc).__name__}: {msg})"
        ) from None
    for key in STATE_KEYS:
        if meta.get(key) != expected[key]:
            raise TrainingError(
                f"{path}: state written with {key}={meta.get(key)!r}, expected "
                f"{expected[key]!r}: it belongs to another joint, config or dataset"
            )
    done = int(meta["epochs_done"])
    if done >= milestone:
        raise TrainingError(
            f"{path}: state has {done} epochs done: expected fewer than the milestone {milestone}"
        )
    members = len(meta["rng_states"])
    if history.shape != (done, members) or raw["W1"].shape[0] != members:
        raise TrainingError(f"{path}: state arrays do not match its {members} members")
    return {
        "arrays": raw,
        "rng_states": meta["rng_states"],
        "epochs_done": done,
        "loss_history": history,
    }


def _save_state(path: Path, state: dict, meta: dict) -> None:
    meta = {**meta, "epochs_done": state["epochs_done"], "rng_states": state["rng_states"]}
    save_npz(
        path,
        format=np.asarray(STATE_FORMAT),
        meta=np.asarray(json.dumps(meta)),
        loss_history=state["loss_history"],
        **state["arrays"],
    )


def _group_arrays(arrays: dict, members: slice) -> dict:
    return {k: (v if k == "iterations" else v[members]) for k, v in arrays.items()}


# --------------------------------------------------------------------------- outputs


def _save_keras(model, path: Path) -> None:
    """``keras.saving.save_model`` to a temporary ``.keras`` name, then rename.

    Keras' serialiser probes for TensorFlow (``tf.available``), so the first save imports
    TensorFlow even on the JAX backend (a few seconds, once per process).
    """
    import tempfile

    import keras

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.keras", dir=path.parent)
    os.close(fd)
    try:
        keras.saving.save_model(model, tmp)
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _loss_csv(history: np.ndarray) -> str:
    folds = history.shape[1]
    lines = ["epoch,mean," + ",".join(f"fold{f}" for f in range(folds))]
    for e, row in enumerate(history, start=1):
        lines.append(f"{e},{row.mean():.9g}," + ",".join(f"{v:.9g}" for v in row))
    return "\n".join(lines) + "\n"


def _summary(values: np.ndarray) -> dict:
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def _clean_stale(out_dir: Path) -> None:
    """Remove a previous job's completion marker and any temporary files left by a kill."""
    (out_dir / "metrics.json").unlink(missing_ok=True)
    for leftover in out_dir.glob(".*.tmp*"):
        if leftover.is_file():
            leftover.unlink(missing_ok=True)


# --------------------------------------------------------------------------- training


def _member_groups(members: int, max_members: int) -> list[slice]:
    """Split ``members`` into contiguous, nearly equal groups of at most ``max_members``."""
    n_groups = math.ceil(members / max_members)
    bounds = np.linspace(0, members, n_groups + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def train_joint(
    X: np.ndarray,
    Y_joint: np.ndarray,
    joint: int,
    cfg: TrainConfig,
    milestone: int,
    previous_state: str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str],
    log: Callable[[str], None] = print,
    *,
    threads: int = 1,
    max_members: int = DEFAULT_MAX_MEMBERS,
) -> dict:
    """Train every RepeatedKFold fold of joint ``joint`` up to ``milestone`` epochs.

    ``X`` (n, 4) m and ``Y_joint`` (n, 240) rad are the cycles and this joint's targets;
    ``previous_state`` is the ``state.npz`` (or its folder) of the previous milestone, or
    None to start from scratch; outputs go to ``out_dir`` (see the module docstring).
    ``log`` receives progress lines (about 20 per job, and the last epoch). ``threads`` sizes
    the backend's thread pools if Keras is not imported yet (see
    :func:`paperrepro.learning.backend.configure`); ``max_members`` caps the members of one
    stacked model (larger groups leave the CPU caches; the grouping does not change any
    member's result). Returns the metrics also written to ``metrics.json``.
    """
    wall_start = time.perf_counter()
    _check_joint(joint)
    joint = int(joint)
    if isinstance(milestone, bool) or not isinstance(milestone, int | np.integer) or milestone < 1:
        raise TrainingError(f"milestone={milestone!r}: expected a positive number of epochs")
    milestone = int(milestone)
    if cfg.batch_size != 1:
        raise TrainingError(
            f"train.batch_size={cfg.batch_size}: the stacked trainer supports only 1 (the paper's)"
        )
    if max_members < 1:
        raise TrainingError(f"max_members={max_members}: expected at least 1")
    X = np.asarray(X)
    Y_joint = np.asarray(Y_joint)
    if X.ndim != 2 or X.shape[1] != 4 or Y_joint.shape != (len(X), OUTPUTS):
        raise DatasetError(
            f"X {X.shape} and Y_joint {Y_joint.shape}: expected (n, 4) and (n, {OUTPUTS})"
        )
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y_joint))):
        raise DatasetError("X or Y_joint has non-finite values: expected finite cycles")
    n = len(X)
    n_used = trimmed_size(n, cfg.n_splits)
    if n_used < cfg.n_splits:
        raise DatasetError(
            f"{n} cycles: expected at least train.n_splits={cfg.n_splits} for the folds"
        )
    X, Y_joint = X[:n_used].astype(np.float32), Y_joint[:n_used].astype(np.float32)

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
    from paperrepro.learning import stacked as st

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _clean_stale(out_dir)

    train_idx, test_idx = fold_indices(n_used, cfg)
    n_folds, n_train = train_idx.shape
    expected = {
        "joint": joint,
        "backend": cfg.backend,
        "batch_size": cfg.batch_size,
        "learning_rate": cfg.learning_rate,
        "n_splits": cfg.n_splits,
        "n_repeats": cfg.n_repeats,
        "random_state": cfg.random_state,
        "seed": cfg.seed,
        "samples_used": n_used,
        "data_sha256": _fingerprint(X, Y_joint),
    }
    seeds = [member_seed(cfg.seed, joint, f) for f in range(n_folds)]
    if previous_state is None:
        generators = [order_generator(cfg.seed, joint, f) for f in range(n_folds)]
        state = _fresh_state(seeds, generators)
    else:
        state = load_state(previous_state, expected, milestone)
        if len(state["rng_states"]) != n_folds:
            raise TrainingError(
                f"{previous_state}: state has {len(state['rng_states'])} folds, expected {n_folds}"
            )
    start_epoch = state["epochs_done"]
    epochs = milestone - start_epoch
    every = max(1, milestone // 20)
    name = JOINT_NAMES[joint]
    log(
        f"joint {joint} ({name}): {n_folds} folds x {n_train} samples, epochs "
        f"{start_epoch} -> {milestone}, backend {backend}, {n_used} of {n} cycles used"
    )

    arrays = {k: np.array(v) for k, v in state["arrays"].items()}
    rng_states = list(state["rng_states"])
    history = np.zeros((milestone, n_folds))
    history[:start_epoch] = state["loss_history"]
    train_mse = np.zeros(n_folds)
    test_mse = np.zeros(n_folds)
    models: dict[int, object] = {}
    train_seconds = 0.0
    bytes_per_epoch = n_train * 4 * (4 + OUTPUTS)

    for group in _member_groups(n_folds, max_members):
        size = group.stop - group.start
        if size not in models:
            models[size] = st.compile_stacked(st.stacked_model(size), cfg.learning_rate, n_train)
        model = models[size]
        group_arrays = _group_arrays(state["arrays"], group)  # every group starts at the state
        st.set_stacked_weights(model, group_arrays)
        st.set_optimizer_state(model, group_arrays)
        generators = []
        for s in rng_states[group]:
            g = np.random.Generator(np.random.PCG64(0))  # state replaced next line
            g.bit_generator.state = s
            generators.append(g)
        chunk = max(1, CHUNK_BYTES // (bytes_per_epoch * size))
        t0 = time.perf_counter()

        def report(epoch, losses, group=group, t0=t0):
            history[epoch - 1, group] = losses
            if epoch % every == 0 or epoch == milestone:
                done = (epoch - start_epoch) * n_train * (group.stop - group.start)
                rate = done / max(time.perf_counter() - t0, 1e-9)
                log(
                    f"joint {joint} folds {group.start}-{group.stop - 1}: epoch "
                    f"{epoch}/{milestone} train loss {losses.mean():.4e} rad^2 "
                    f"({rate:,.0f} member-steps/s)"
                )

        epoch = start_epoch
        while epoch < milestone:
            count = min(chunk, milestone - epoch)
            orders = draw_orders(generators, count, n_train)
            xs, ys = st.epoch_layout(X, Y_joint, train_idx[group], orders)
            st.fit_epochs(model, xs, ys, n_train, initial_epoch=epoch, on_epoch=report)
            epoch += count
        train_seconds += time.perf_counter() - t0

        for key, value in {**st.stacked_weights(model), **st.optimizer_state(model)}.items():
            if key == "iterations":
                arrays[key] = value
            else:
                arrays[key][group] = value
        rng_states[group] = [g.bit_generator.state for g in generators]
        for part, idx in ((train_mse, train_idx[group]), (test_mse, test_idx[group])):
            pred = st.predict_members(model, X[idx.T])  # (n_part, K, 240)
            err = pred.astype(np.float64) - Y_joint[idx.T].astype(np.float64)
            part[group] = np.mean(err**2, axis=(0, 2))
        for k in range(size):
            member = st.extract_member(model, k, cfg.learning_rate)
            _save_keras(member, out_dir / f"fold{group.start + k}.keras")

    final = {
        "arrays": arrays,
        "rng_states": rng_states,
        "epochs_done": milestone,
        "loss_history": history,
    }
    _save_state(out_dir / "state.npz", final, expected)
    write_text(out_dir / "loss.csv", _loss_csv(history))

    member_steps = epochs * n_train * n_folds
    stacked_steps = epochs * n_train * len(_member_groups(n_folds, max_members))
    folds = []
    for f in range(n_folds):
        folds.append(
            {
                "fold": f,
                "repeat": f // cfg.n_splits,
                "split": f % cfg.n_splits,
                "seed": seeds[f],
                "train_mse_rad2": float(train_mse[f]),
                "train_rmse_rad": float(np.sqrt(train_mse[f])),
                "test_mse_rad2": float(test_mse[f]),
                "test_rmse_rad": float(np.sqrt(test_mse[f])),
                "final_epoch_loss_rad2": float(history[-1, f]),
            }
        )
    metrics = {
        "joint": joint,
        "joint_name": name,
        "epochs": milestone,
        "epochs_resumed_from": start_epoch,
        "epochs_trained": epochs,
        "folds": folds,
        "train_mse_rad2": _summary(train_mse),
        "train_rmse_rad": _summary(np.sqrt(train_mse)),
        "test_mse_rad2": _summary(test_mse),
        "test_rmse_rad": _summary(np.sqrt(test_mse)),
        "std_ddof": 0,
        "samples": n,
        "samples_used": n_used,
        "samples_trimmed": n - n_used,
        "train_samples": n_train,
        "test_samples": int(test_idx.shape[1]),
        "n_splits": cfg.n_splits,
        "n_repeats": cfg.n_repeats,
        "random_state": cfg.random_state,
        "seed": cfg.seed,
        "learning_rate": cfg.learning_rate,
        "batch_size": cfg.batch_size,
        "backend": backend,
        "max_members": max_members,
        "wall_seconds": time.perf_counter() - wall_start,
        "train_seconds": train_seconds,
        "steps_per_second": stacked_steps / train_seconds if epochs else 0.0,
        "member_steps_per_second": member_steps / train_seconds if epochs else 0.0,
        "us_per_member_step": train_seconds / member_steps * 1e6 if epochs else 0.0,
    }
    with atomic_write(out_dir / "metrics.json") as handle:  # last: marks the job complete
        handle.write(json.dumps(metrics, indent=2) + "\n")
    log(
        f"joint {joint}: {milestone} epochs done, test RMSE "
        f"{metrics['test_rmse_rad']['mean']:.4e} +- {metrics['test_rmse_rad']['std']:.1e} rad"
    )
    return metrics


__all__ = [
    "DEFAULT_MAX_MEMBERS",
    "TrainingError",
    "draw_orders",
    "fold_indices",
    "load_joint",
    "load_state",
    "member_seed",
    "order_generator",
    "train_joint",
    "trimmed_size",
]
