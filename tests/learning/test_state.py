"""The training state: one writer and one reader, exact keys, a format tag, resumability."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from paperrepro.io import save_npz
from paperrepro.learning.folds import order_generator, restored_generator
from paperrepro.learning.state import (
    STATE_FORMAT,
    WEIGHT_NAMES,
    StateSettings,
    TrainingError,
    TrainingState,
)

SHAPES = {"W1": (4, 16), "b1": (16,), "W2": (16, 48), "b2": (48,), "W3": (48, 240), "b3": (240,)}
SETTINGS = StateSettings(
    joint=5,
    backend="jax",
    batch_size=1,
    learning_rate=0.001,
    n_splits=4,
    n_repeats=1,
    random_state=1,
    seed=0,
    samples_used=24,
    data_sha256="0" * 64,
)


def a_state(folds: int = 3, epochs: int = 2) -> TrainingState:
    """A state of ``folds`` folds with random float32 arrays and advanced Generators."""
    rng = np.random.default_rng(7)

    def arrays() -> dict[str, np.ndarray]:
        return {n: rng.normal(size=(folds, *s)).astype(np.float32) for n, s in SHAPES.items()}

    generators = [order_generator(0, 5, f) for f in range(folds)]
    for g in generators:
        g.permutation(18)
    return TrainingState(
        settings=SETTINGS,
        weights=arrays(),
        momentum=arrays(),
        velocity={k: np.abs(v) for k, v in arrays().items()},
        iterations=36,
        rng_states=tuple(g.bit_generator.state for g in generators),
        loss_history=rng.uniform(size=(epochs, folds)),
    )


def assert_same(a: TrainingState, b: TrainingState) -> None:
    assert a.settings == b.settings and a.iterations == b.iterations
    assert a.rng_states == b.rng_states
    assert np.array_equal(a.loss_history, b.loss_history)
    assert a.loss_history.dtype == b.loss_history.dtype
    for field in ("weights", "momentum", "velocity"):
        for name in WEIGHT_NAMES:
            x, y = getattr(a, field)[name], getattr(b, field)[name]
            assert x.dtype == y.dtype == np.float32 and np.array_equal(x, y), (field, name)


def raw(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    state = a_state()
    state.save(tmp_path / "state.npz")
    assert_same(TrainingState.load(tmp_path / "state.npz"), state)
    assert_same(TrainingState.load(tmp_path), state)  # the folder holding it
    arrays = raw(tmp_path / "state.npz")
    moments = [f"{p}_{n}" for n in WEIGHT_NAMES for p in ("m", "v")]
    assert list(arrays) == ["format", "meta", "loss_history", *WEIGHT_NAMES, *moments, "iterations"]
    assert str(arrays["format"]) == STATE_FORMAT
    assert arrays["iterations"].dtype == np.int64 and arrays["iterations"].shape == ()
    meta = json.loads(str(arrays["meta"]))
    assert list(meta)[:10] == [f.name for f in dataclasses.fields(StateSettings)]
    assert meta["epochs_done"] == 2 and len(meta["rng_states"]) == 3
    # A restored Generator continues the saved one's stream.
    again = order_generator(0, 5, 1)
    again.permutation(18)
    assert np.array_equal(
        restored_generator(meta["rng_states"][1]).permutation(18), again.permutation(18)
    )


def test_the_state_is_frozen_and_checks_its_own_shapes() -> None:
    state = a_state()
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.iterations = 0  # type: ignore[misc]
    with pytest.raises(ValueError, match="weights keys"):
        dataclasses.replace(state, weights={**state.weights, "w1": state.weights["W1"]})
    with pytest.raises(ValueError, match="loss_history of shape"):
        dataclasses.replace(state, loss_history=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="its moment"):
        dataclasses.replace(state, momentum={**state.momentum, "b3": np.zeros((3, 239))})


def test_members_and_join_are_inverse() -> None:
    state = a_state(folds=5)
    parts = [state.members(slice(0, 2)), state.members(slice(2, 5))]
    assert [p.folds for p in parts] == [2, 3]
    assert_same(TrainingState.join(parts), state)
    with pytest.raises(ValueError, match="one milestone"):
        TrainingState.join([parts[0], dataclasses.replace(parts[1], iterations=1)])


def rewritten(tmp_path: Path, change) -> Path:
    """A saved state whose raw arrays went through ``change(dict)`` (in place)."""
    good = tmp_path / "good.npz"
    a_state().save(good)
    arrays = raw(good)
    change(arrays)
    bad = tmp_path / "bad.npz"
    save_npz(bad, **arrays)
    return bad


def _meta(change):
    def edit(arrays):
        meta = json.loads(str(arrays["meta"]))
        change(meta)
        arrays["meta"] = np.asarray(json.dumps(meta))

    return edit


@pytest.mark.parametrize(
    ("change", "text"),
    [
        (
            lambda a: a.__setitem__("m_w1", a.pop("m_W1")),
            "lacks ['m_W1'] and has unexpected ['m_w1']",
        ),
        (lambda a: a.pop("iterations"), "lacks ['iterations']"),
        (lambda a: a.__setitem__("extra", np.zeros(1)), "unexpected ['extra']"),
        (lambda a: a.__setitem__("format", np.asarray("paperrepro.stacked-state/0")), "format"),
        (lambda a: a.pop("format"), "not a readable training state: format"),
        (_meta(lambda m: m.__setitem__("epoch_done", m.pop("epochs_done"))), "meta has"),
        (_meta(lambda m: m.__setitem__("epochs_done", 3)), "loss_history of shape (2, 3)"),
        (lambda a: a.__setitem__("v_W2", a["v_W2"][:2]), "do not fit together"),
        (_meta(lambda m: m["rng_states"][1].__setitem__("bit_generator", "MT19937")), "PCG64"),
        (lambda a: a.__setitem__("meta", np.asarray("{not json")), "not a readable training state"),
    ],
)
def test_a_misspelt_missing_or_foreign_key_is_a_one_line_error(
    tmp_path: Path, change, text
) -> None:
    path = rewritten(tmp_path, change)
    with pytest.raises(TrainingError) as info:
        TrainingState.load(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: ") and text in message, message


def test_check_continues_names_the_first_foreign_setting(tmp_path: Path) -> None:
    state = a_state()
    state.check_continues(SETTINGS, 3, "s.npz")
    with pytest.raises(TrainingError, match=r"^s.npz: state written with seed=0, expected 9: "):
        state.check_continues(dataclasses.replace(SETTINGS, seed=9), 3, "s.npz")
    with pytest.raises(TrainingError, match="2 epochs done: expected fewer than the milestone 2"):
        state.check_continues(SETTINGS, 2, "s.npz")
