"""The proposed method's twelve joint models (Sec. 5): loaded once, evaluated as one array pass.

Each joint's Table-4 MLP is loaded once from its fold's ``.keras`` file
(``models/joint{j}/epochs{E}/fold{f}.keras``, or ``final.keras`` for the final model); its
weights are then stacked into arrays and a cycle is one batched forward pass of all twelve
in NumPy, with no framework call per cycle:
x (4,) -> ReLU(x W1 + b1) -> ReLU(. W2 + b2) -> . W3 + b3 = 240 targets per joint.
``tests/learning/test_joint_models.py`` checks it against ``model.predict``.

Which fold serves each joint is ``eval.fold_rule``: ``fixed`` takes fold ``eval.fold`` for
every joint, ``best`` each joint's fold with the lowest held-out RMSE in its ``metrics.json``,
``all`` each joint's final model, fitted on every cycle (``train.final_model``; :data:`FINAL`
in place of a fold number).
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paperrepro.robot.model import JOINT_NAMES, N_JOINTS

FINAL = "final"  # the final model's "fold": final.keras, fitted on every cycle
Fold = int | str  # a fold number, or FINAL


class ModelFileError(FileNotFoundError):
    """A joint model that is missing or unusable (one line naming the joint and the file)."""


def joint_dir(models_dir: str | os.PathLike[str], joint: int, epochs: int) -> Path:
    return Path(models_dir) / f"joint{joint}" / f"epochs{epochs}"


def _where(joint: int) -> str:
    return f"joint {joint} ({JOINT_NAMES[joint]})"


def model_file(models_dir: str | os.PathLike[str], joint: int, epochs: int, fold: Fold) -> Path:
    """The ``.keras`` file of fold ``fold`` (or the final model, :data:`FINAL`) of a joint."""
    name = "final" if fold == FINAL else f"fold{fold}"
    return joint_dir(models_dir, joint, epochs) / f"{name}.keras"


def _what(fold: Fold) -> str:
    return "the final model" if fold == FINAL else f"fold {fold}"


def choose_folds(
    models_dir: str | os.PathLike[str], epochs: int, rule: str, fold: int
) -> tuple[Fold, ...]:
    """The fold serving each joint: ``fold`` for all (``fixed``), each joint's best, or
    :data:`FINAL` for all (``all``)."""
    if rule == "fixed":
        return (fold,) * N_JOINTS
    if rule == "all":
        return (FINAL,) * N_JOINTS
    if rule != "best":
        raise ValueError(f"fold rule {rule!r}: expected 'fixed', 'best' or 'all'")
    folds = []
    for j in range(N_JOINTS):
        path = joint_dir(models_dir, j, epochs) / "metrics.json"
        try:
            metrics = json.loads(path.read_text())
            rmse = [f["test_rmse_rad"] for f in metrics["folds"]]
        except FileNotFoundError:
            raise ModelFileError(f"{_where(j)}: no metrics file {path} (run train_joint)") from None
        except (ValueError, KeyError, TypeError) as exc:
            raise ModelFileError(f"{_where(j)}: unreadable metrics file {path} ({exc})") from None
        folds.append(int(np.argmin(rmse)))
    return tuple(folds)


@dataclass(frozen=True, eq=False)
class JointModels:
    """The twelve joint MLPs as stacked weight arrays (joint-index order)."""

    W1: np.ndarray  # (12, 4, 16)
    b1: np.ndarray  # (12, 1, 16)
    W2: np.ndarray  # (12, 16, 48)
    b2: np.ndarray  # (12, 1, 48)
    W3: np.ndarray  # (12, 48, 240)
    b3: np.ndarray  # (12, 1, 240)
    sources: tuple[str, ...]  # the file each joint came from

    @classmethod
    def from_weights(cls, weights: Sequence[Sequence[np.ndarray]], sources: Sequence[str]):
        """From each joint's ``model.get_weights()`` (W1, b1, W2, b2, W3, b3)."""
        if len(weights) != N_JOINTS:
            raise ValueError(f"{len(weights)} joint models: expected {N_JOINTS}")
        stacked = [np.stack([np.asarray(w[i], np.float64) for w in weights]) for i in range(6)]
        for i in (1, 3, 5):
            stacked[i] = stacked[i][:, None, :]
        return cls(*stacked, sources=tuple(str(s) for s in sources))

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Targets ``(b, 240, 12)`` (rad) for inputs ``x (b, 4)`` = (S_x, S_y, G_x, G_y) (m)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.W1.shape[1]:
            raise ValueError(f"inputs of shape {x.shape}: expected (b, {self.W1.shape[1]})")
        h = np.maximum(np.matmul(x[None], self.W1) + self.b1, 0.0)  # (12, b, 16)
        h = np.maximum(np.matmul(h, self.W2) + self.b2, 0.0)
        return np.transpose(np.matmul(h, self.W3) + self.b3, (1, 2, 0))

    def cycle(self, s_xy: np.ndarray, g_xy: np.ndarray) -> np.ndarray:
        """One cycle's targets ``(240, 12)`` (rad) from S and G (m)."""
        return self.predict(np.r_[s_xy, g_xy][None])[0]


def _archive_damage(path: Path) -> str:
    """Why ``path`` is not a complete ``.keras`` archive, or "" if it is one.

    Keras reports any file that is not a zip archive as "File not found", so a truncated
    model is told apart here first: not a zip (its central directory, at the end, is cut
    off), a member whose CRC fails, or a missing part.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
            names = set(archive.namelist())
    except zipfile.BadZipFile as exc:
        return f"not a zip archive, truncated or damaged: {exc}"
    except (OSError, EOFError, zlib.error) as exc:
        return f"damaged zip archive: {type(exc).__name__}: {exc}"
    if bad is not None:
        return f"damaged zip archive: {bad} fails its CRC check"
    missing = sorted({"config.json", "model.weights.h5"} - names)
    return f"zip archive without {', '.join(missing)}" if missing else ""


def load_joint_models(
    models_dir: str | os.PathLike[str], epochs: int, folds: Sequence[Fold]
) -> JointModels:
    """Load fold ``folds[j]`` (or :data:`FINAL`) of each joint at ``epochs`` with ``keras.saving``.

    Call :func:`paperrepro.learning.backend.configure` first. A missing or unreadable file is a
    :class:`ModelFileError` naming the joint and the file.
    """
    import keras

    if len(folds) != N_JOINTS:
        raise ValueError(f"{len(folds)} folds: expected one per joint ({N_JOINTS})")
    weights, sources = [], []
    for j, fold in enumerate(folds):
        path = model_file(models_dir, j, epochs, fold)
        if not path.is_file():
            hint = " (train.final_model=true)" if fold == FINAL else ""
            raise ModelFileError(
                f"{_where(j)}: no model file {path}: expected {_what(fold)} of train_joint at "
                f"{epochs} epochs{hint}"
            )
        damage = _archive_damage(path)
        if damage:
            raise ModelFileError(
                f"{_where(j)}: unreadable model file {path} ({damage}): expected the complete "
                f".keras archive of {_what(fold)} at {epochs} epochs (rerun train_joint)"
            )
        try:
            model = keras.saving.load_model(path, compile=False)
        except Exception as exc:  # Keras raises many types for a damaged archive
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise ModelFileError(
                f"{_where(j)}: unreadable model file {path} ({type(exc).__name__}: {first})"
            ) from None
        w = model.get_weights()
        shapes = [a.shape for a in w]
        if shapes != [(4, 16), (16,), (16, 48), (48,), (48, 240), (240,)]:
            raise ModelFileError(f"{_where(j)}: {path} has weights {shapes}: expected Table 4's")
        weights.append(w)
        sources.append(str(path))
    return JointModels.from_weights(weights, sources)
