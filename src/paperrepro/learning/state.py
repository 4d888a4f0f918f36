"""The resumable training state of one joint's folds: ``models/joint{j}/epochs{E}/state.npz``.

A :class:`TrainingState` is everything a later milestone needs to continue exactly where
this one stopped: the stacked weights of every fold (W1 (F, 4, 16), b1 (F, 16), W2 (F, 16,
48), b2 (F, 48), W3 (F, 48, 240), b3 (F, 240), float32), Adam's first and second moments of
each (same shapes) and its step count (shared: every fold takes the same steps), each fold's
epoch-order Generator state (PCG64), the per-epoch mean training loss of every fold so far
(epochs_done, F) rad^2, the settings it belongs to (:class:`StateSettings`), and the index of
its first fold (a training job's chunk of folds ``first_fold .. first_fold + F - 1``,
``train.folds_per_job``; the chunk's state is ``models/joint{j}/epochs{E}/folds{a}-{b}/
state.npz``).

On disk (one writer, :meth:`TrainingState.save`, one reader, :meth:`TrainingState.load`):
``format`` = ``paperrepro.stacked-state/2``, ``meta`` (one JSON object: the settings, then
``epochs_done``, ``first_fold`` and ``rng_states``), ``loss_history``, the six weights by
name, ``m_{name}`` and ``v_{name}`` per weight, and ``iterations``. The reader accepts
exactly these keys: a missing, misspelt or extra key is an error naming the file and the key.

The final model of ``train.final_model`` (one member trained on every cycle) has a state of
its own in the same format with one member, ``final_state.npz`` (:func:`final_state_file`):
it takes more steps per epoch than the folds, so its Adam step count differs.

This module does not import Keras.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro.io import load_npz, save_npz

STATE_FORMAT = "paperrepro.stacked-state/2"
WEIGHT_NAMES = ("W1", "b1", "W2", "b2", "W3", "b3")  # Table-4 order of model.get_weights()
_META_EXTRA = ("epochs_done", "first_fold", "rng_states")


class TrainingError(ValueError):
    """A training input (state, settings) that cannot be used (one-line message)."""


@dataclass(frozen=True)
class StateSettings:
    """The settings a state belongs to: resuming with any other value is an error."""

    joint: int
    backend: str
    batch_size: int
    learning_rate: float
    n_splits: int
    n_repeats: int
    random_state: int
    seed: int
    samples_used: int  # cycles after trimming to a multiple of n_splits
    data_sha256: str  # of the float32 X and Y_joint the folds are cut from


def state_file(path: str | os.PathLike[str]) -> Path:
    """``path``, or the ``state.npz`` inside it if it is a folder."""
    path = Path(path)
    return path / "state.npz" if path.is_dir() else path


def final_state_file(path: str | os.PathLike[str]) -> Path:
    """The final model's ``final_state.npz`` beside the folds' state at ``path``.

    ``path`` is a milestone's folder or its ``state.npz``, as for :func:`state_file`.
    """
    return state_file(path).with_name("final_state.npz")


def _npz_keys() -> set[str]:
    moments = {f"{p}_{n}" for p in ("m", "v") for n in WEIGHT_NAMES}
    return {"format", "meta", "loss_history", "iterations", *WEIGHT_NAMES, *moments}


@dataclass(frozen=True, eq=False)
class TrainingState:
    """The state of F folds after ``epochs_done`` epochs (see the module docstring)."""

    settings: StateSettings
    weights: dict[str, np.ndarray]  # by WEIGHT_NAMES, leading axis F
    momentum: dict[str, np.ndarray]  # Adam's first moments, same keys and shapes
    velocity: dict[str, np.ndarray]  # Adam's second moments, same keys and shapes
    iterations: int  # Adam's step count
    rng_states: tuple[dict, ...]  # per fold: its order Generator's bit_generator.state
    loss_history: np.ndarray  # (epochs_done, F) rad^2
    first_fold: int = 0  # the joint's fold index of member 0

    def __post_init__(self) -> None:
        for field in ("weights", "momentum", "velocity"):
            names = tuple(getattr(self, field))
            if names != WEIGHT_NAMES:
                raise ValueError(f"{field} keys {names}: expected {WEIGHT_NAMES}")
        folds = len(self.rng_states)
        if self.loss_history.ndim != 2 or self.loss_history.shape[1] != folds:
            raise ValueError(
                f"loss_history of shape {self.loss_history.shape}: expected (epochs, {folds})"
            )
        for name, w in self.weights.items():
            for moment in (self.momentum[name], self.velocity[name]):
                if w.shape[:1] != (folds,) or moment.shape != w.shape:
                    raise ValueError(
                        f"{name} of shape {w.shape} and its moment {moment.shape}: expected "
                        f"equal shapes with {folds} folds first"
                    )

    @classmethod
    def fresh(
        cls, settings: StateSettings, weights: dict[str, np.ndarray], rng_states: list[dict]
    ) -> TrainingState:
        """Epoch 0: the initial stacked ``weights``, zero Adam moments, fresh Generators."""
        return cls(
            settings=settings,
            weights=dict(weights),
            momentum={name: np.zeros_like(w) for name, w in weights.items()},
            velocity={name: np.zeros_like(w) for name, w in weights.items()},
            iterations=0,
            rng_states=tuple(rng_states),
            loss_history=np.zeros((0, len(rng_states))),
        )

    @property
    def epochs_done(self) -> int:
        return int(self.loss_history.shape[0])

    @property
    def folds(self) -> int:
        return len(self.rng_states)

    @property
    def fold_range(self) -> range:
        """The joint's folds this state holds."""
        return range(self.first_fold, self.first_fold + self.folds)

    def members(self, group: slice) -> TrainingState:
        """The state of folds ``group`` alone."""
        return dataclasses.replace(
            self,
            weights={k: v[group] for k, v in self.weights.items()},
            momentum={k: v[group] for k, v in self.momentum.items()},
            velocity={k: v[group] for k, v in self.velocity.items()},
            rng_states=self.rng_states[group],
            loss_history=self.loss_history[:, group],
            first_fold=self.first_fold + range(self.folds)[group].start,
        )

    @classmethod
    def join(cls, parts: list[TrainingState]) -> TrainingState:
        """The states of consecutive groups of folds as one (all at the same epoch and step)."""
        first = parts[0]
        if any(
            (p.epochs_done, p.iterations) != (first.epochs_done, first.iterations) for p in parts
        ):
            raise ValueError("states at different epochs or steps: expected one milestone")
        for a, b in itertools.pairwise(parts):
            if b.first_fold != a.first_fold + a.folds:
                raise ValueError(
                    f"states of folds {a.fold_range} and {b.fold_range}: expected consecutive folds"
                )

        def joined(field: str) -> dict[str, np.ndarray]:
            return {n: np.concatenate([getattr(p, field)[n] for p in parts]) for n in WEIGHT_NAMES}

        return cls(
            settings=first.settings,
            weights=joined("weights"),
            momentum=joined("momentum"),
            velocity=joined("velocity"),
            iterations=first.iterations,
            rng_states=tuple(s for p in parts for s in p.rng_states),
            loss_history=np.concatenate([p.loss_history for p in parts], axis=1),
            first_fold=first.first_fold,
        )

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write ``state.npz`` atomically (the layout of the module docstring)."""
        meta = {
            **dataclasses.asdict(self.settings),
            "epochs_done": self.epochs_done,
            "first_fold": self.first_fold,
            "rng_states": list(self.rng_states),
        }
        arrays = dict(self.weights)
        for name in WEIGHT_NAMES:
            arrays[f"m_{name}"] = self.momentum[name]
            arrays[f"v_{name}"] = self.velocity[name]
        save_npz(
            path,
            format=np.asarray(STATE_FORMAT),
            meta=np.asarray(json.dumps(meta)),
            loss_history=self.loss_history,
            **arrays,
            iterations=np.asarray(self.iterations, dtype=np.int64),
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> TrainingState:
        """Read a ``state.npz`` (or the folder holding one) written by :meth:`save`.

        Raises :class:`TrainingError` (one line naming the file) if it is missing,
        unreadable, of another format, or has keys or shapes other than :meth:`save` writes.
        """
        path = state_file(path)
        raw = load_npz(
            path,
            TrainingError,
            "training state",
            " (expected the state.npz of the previous milestone)",
        )
        if str(raw.get("format", "")) != STATE_FORMAT:
            raise TrainingError(
                f"{path}: not a readable training state: format {str(raw.get('format'))!r}, "
                f"expected {STATE_FORMAT!r}"
            )
        expected = _npz_keys()
        if set(raw) != expected:
            raise TrainingError(
                f"{path}: training state lacks {sorted(expected - set(raw))} and has "
                f"unexpected {sorted(set(raw) - expected)}: expected the keys of {STATE_FORMAT}"
            )
        try:
            meta = json.loads(str(raw["meta"]))
        except ValueError as exc:
            raise TrainingError(f"{path}: not a readable training state (meta: {exc})") from None
        fields = [f.name for f in dataclasses.fields(StateSettings)]
        if not isinstance(meta, dict) or sorted(meta) != sorted([*fields, *_META_EXTRA]):
            got = sorted(meta) if isinstance(meta, dict) else type(meta).__name__
            raise TrainingError(
                f"{path}: training state meta has {got}: expected {[*fields, *_META_EXTRA]}"
            )
        rng_states = meta["rng_states"]
        if not isinstance(rng_states, list) or not all(
            isinstance(r, dict) and r.get("bit_generator") == "PCG64" for r in rng_states
        ):
            raise TrainingError(
                f"{path}: training state rng_states: expected one PCG64 Generator state per fold"
            )
        first_fold = meta["first_fold"]
        if isinstance(first_fold, bool) or not isinstance(first_fold, int) or first_fold < 0:
            raise TrainingError(
                f"{path}: training state first_fold={first_fold!r}: expected a fold index >= 0"
            )
        history = raw["loss_history"]
        if history.ndim != 2 or history.shape[0] != meta["epochs_done"]:
            raise TrainingError(
                f"{path}: loss_history of shape {history.shape}: expected "
                f"({meta['epochs_done']}, folds) for epochs_done={meta['epochs_done']}"
            )
        try:
            return cls(
                settings=StateSettings(**{k: meta[k] for k in fields}),
                weights={n: raw[n] for n in WEIGHT_NAMES},
                momentum={n: raw[f"m_{n}"] for n in WEIGHT_NAMES},
                velocity={n: raw[f"v_{n}"] for n in WEIGHT_NAMES},
                iterations=int(raw["iterations"]),
                rng_states=tuple(rng_states),
                loss_history=history,
                first_fold=first_fold,
            )
        except ValueError as exc:
            raise TrainingError(f"{path}: state arrays do not fit together ({exc})") from None

    def check_continues(
        self, settings: StateSettings, milestone: int, source: str | os.PathLike[str]
    ) -> None:
        """Raise :class:`TrainingError` unless this state can be resumed to ``milestone``.

        It must have been written for ``settings`` and be short of ``milestone`` epochs;
        ``source`` (the file it came from) leads the message.
        """
        for key, want in dataclasses.asdict(settings).items():
            got = getattr(self.settings, key)
            if got != want:
                raise TrainingError(
                    f"{source}: state written with {key}={got!r}, expected {want!r}: it "
                    "belongs to another joint, config or dataset"
                )
        if self.epochs_done >= milestone:
            raise TrainingError(
                f"{source}: state has {self.epochs_done} epochs done: expected fewer than the "
                f"milestone {milestone}"
            )


__all__ = [
    "STATE_FORMAT",
    "WEIGHT_NAMES",
    "StateSettings",
    "TrainingError",
    "TrainingState",
    "final_state_file",
    "state_file",
]
