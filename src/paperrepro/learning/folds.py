"""The folds of one joint: trimming, RepeatedKFold rows, seeds, epoch orders, member groups.

Fold f (f = repeat * n_splits + split, in the order ``RepeatedKFold.split`` yields them) of
joint j is initialised by ``table4_model(member_seed(seed, j, f))`` and draws its per-epoch
sample orders from its own Generator (PCG64 of ``SeedSequence(seed, (j, f, 1))``): all
derived from ``train.seed``, the joint and the fold, never from how folds are grouped.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from paperrepro.config import TrainConfig
from paperrepro.io import load_npz, save_npz


def trimmed_size(n: int, n_splits: int) -> int:
    """The number of cycles kept: the largest multiple of ``n_splits`` not above ``n``."""
    return n - n % n_splits


def repeated_kfold(
    n_used: int, n_splits: int, n_repeats: int, random_state: int
) -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn's RepeatedKFold over ``n_used`` cycles: train (F, n_train) and test
    (F, n_test) rows, F = n_splits * n_repeats, in the order ``split`` yields them."""
    from sklearn.model_selection import RepeatedKFold

    splitter = RepeatedKFold(n_splits=n_splits, n_repeats=n_repeats, random_state=random_state)
    pairs = list(splitter.split(np.arange(n_used)))
    return np.stack([tr for tr, _ in pairs]), np.stack([te for _, te in pairs])


def fold_indices(n_used: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """:func:`repeated_kfold` with ``train.n_splits``, ``n_repeats`` and ``random_state``."""
    return repeated_kfold(n_used, cfg.n_splits, cfg.n_repeats, cfg.random_state)


FOLDS_FORMAT = 1  # bump when the folds file's fields change


class FoldsError(ValueError):
    """A folds file that is missing, unreadable or made for other cycles or settings."""


def save_folds(path, n_used: int, n_splits: int, n_repeats: int, random_state: int) -> None:
    """Write :func:`repeated_kfold` of ``n_used`` cycles to ``path`` (atomically), with what
    the rows were made for. The training jobs read it instead of importing scikit-learn
    each (1.4 s a job)."""
    train, test = repeated_kfold(n_used, n_splits, n_repeats, random_state)
    save_npz(
        path,
        format=np.int64(FOLDS_FORMAT),
        train=train,
        test=test,
        settings=np.array([n_used, n_splits, n_repeats, random_state]),
    )


def load_folds(path, n_used: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """The train and test rows :func:`save_folds` wrote, checked against ``n_used`` and
    ``cfg``: a file made for other cycles or settings raises :class:`FoldsError`."""
    data = load_npz(path, FoldsError, "folds file", tag=FOLDS_FORMAT)
    want = [n_used, cfg.n_splits, cfg.n_repeats, cfg.random_state]
    have = [int(v) for v in data["settings"]]
    if have != want:
        raise FoldsError(
            f"{path}: folds of {have[0]} cycles, n_splits={have[1]}, n_repeats={have[2]}, "
            f"random_state={have[3]}: expected {want[0]} cycles, n_splits={want[1]}, "
            f"n_repeats={want[2]}, random_state={want[3]}"
        )
    return data["train"], data["test"]


def member_seed(seed: int, joint: int, fold: int) -> int:
    """The ``table4_model`` seed of fold ``fold`` of joint ``joint`` (in [0, 2^31))."""
    words = np.random.SeedSequence(int(seed), spawn_key=(int(joint), int(fold), 0))
    return int(words.generate_state(1)[0]) & 0x7FFFFFFF


def order_generator(seed: int, joint: int, fold: int) -> np.random.Generator:
    """The fresh Generator of fold ``fold``'s per-epoch sample orders."""
    sequence = np.random.SeedSequence(int(seed), spawn_key=(int(joint), int(fold), 1))
    return np.random.Generator(np.random.PCG64(sequence))


def restored_generator(state: dict) -> np.random.Generator:
    """A PCG64 Generator at ``state`` (a ``bit_generator.state`` dict)."""
    generator = np.random.Generator(np.random.PCG64(0))  # seed irrelevant: state replaced
    generator.bit_generator.state = state
    return generator


def draw_orders(generators: list[np.random.Generator], epochs: int, n_train: int) -> np.ndarray:
    """The next ``epochs`` permutations of each member: (epochs, K, n_train), advancing them."""
    orders = np.empty((epochs, len(generators), n_train), dtype=np.int64)
    for k, rng in enumerate(generators):
        for e in range(epochs):
            orders[e, k] = rng.permutation(n_train)
    return orders


def member_groups(members: int, max_members: int) -> list[slice]:
    """Split ``members`` into contiguous, nearly equal groups of at most ``max_members``."""
    n_groups = math.ceil(members / max_members)
    bounds = np.linspace(0, members, n_groups + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


__all__ = [
    "FOLDS_FORMAT",
    "FoldsError",
    "draw_orders",
    "fold_indices",
    "load_folds",
    "member_groups",
    "member_seed",
    "order_generator",
    "repeated_kfold",
    "restored_generator",
    "save_folds",
    "trimmed_size",
]
