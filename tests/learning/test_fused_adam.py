"""The fused Adam kernel: Keras' update bit for bit, built once, clear errors where it cannot be."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from paperrepro.learning.backend import configure, current_backend

if current_backend() is None:
    configure("jax", 1)  # before keras is imported anywhere in this process

import keras
import numpy as np

from paperrepro.learning import fused_adam
from paperrepro.learning import stacked as st

needs_kernel = pytest.mark.skipif(
    not fused_adam.available(), reason=f"fused Adam unavailable: {fused_adam.status()}"
)


def cycles(n: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Cycle-shaped data: X (n, 4) m, Y (n, 240) rad."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.5, 0.5, (n, 4)).astype("float32")
    t = np.linspace(0.0, 1.0, 240, dtype="float32")
    Y = 0.3 * np.sin(2 * np.pi * t[None] + 3 * X[:, :1]) + 0.2 * X[:, 1:2] * np.cos(4 * np.pi * t)
    return X, Y.astype("float32")


def extreme_moments(model, seed: int = 0) -> None:
    """Adam's moments set far from a fresh start, at step 5000: second moments from 1e-40
    (below float32's normal range) to 1e2 and exact zeros, first moments of either sign,
    tiny and zero, so that every square root, division and sign of zero is exercised."""
    rng = np.random.default_rng(seed)
    momentum, velocity = {}, {}
    for name, w in st.stacked_weights(model).items():
        v = (10.0 ** rng.uniform(-40, 2, w.shape)).astype("float32")
        v[rng.random(w.shape) < 0.1] = 0.0
        m = (rng.normal(0, 1e-3, w.shape) * 10.0 ** rng.uniform(-30, 0, w.shape)).astype("float32")
        m[rng.random(w.shape) < 0.1] = 0.0
        momentum[name], velocity[name] = m, v
    st.set_adam_state(model, 5000, momentum, velocity)


def silent_units(model, trap: str | None = None) -> None:
    """Silent rows in every layer, at step 5000 (``mlp_epoch.cc``: a row whose input is zero
    and whose first moments are zero updates without the divider): layer-2 units 0-9 off for
    every sample (bias -50), units 10-11 off but where x0 > 0.3 (their rows leave silence and
    come back), layer-1 units 0-3 off; the first moments of the rows they feed zero (+0 and -0
    alike), and of input 3 (zero in most samples: see :func:`train`). One such row has a
    denormal first moment (not silent: its bits are nonzero). A ``trap`` makes a row look
    silent but for one value, so that Keras' update turns the network to NaN: "v3" a second
    moment of inf in W3, "v2" one in W2, "w1" a weight of inf in the row of W1 whose input is
    then always zero (Keras' forward pass turns its unit and everything after it NaN, while
    the ReLUs' masks keep W1 finite); "y" (in :func:`train`) a NaN target, so that every
    gradient turns NaN while rows are silent."""
    w = st.stacked_weights(model)
    w["b1"][:, :4] = -50.0
    w["b2"][:, :10] = -50.0
    w["b2"][:, 10:12] = -0.3
    w["W2"][:, :, 10:12] = 0.0
    w["W1"][:, :, 4] = 0.0
    w["W1"][:, 0, 4] = 1.0  # layer-1 unit 4 = max(x0 + b, 0), then units 10-11 of layer 2
    w["b1"][:, 4] = 0.0
    w["W2"][:, 4, 10:12] = 1.0
    rng = np.random.default_rng(1)
    momentum, velocity = {}, {}
    for name, x in w.items():
        velocity[name] = np.abs(rng.normal(0, 1e-6, x.shape)).astype("float32")
        momentum[name] = rng.normal(0, 1e-4, x.shape).astype("float32")
    for name, rows in (("W3", slice(0, 12)), ("W2", slice(0, 4)), ("W1", slice(3, 4))):
        momentum[name][:, rows, :] = 0.0
        momentum[name][:, rows, ::3] = -0.0
    momentum["W3"][:, 1, 5] = 1e-40
    if trap == "v3":
        velocity["W3"][:, 2, 7] = np.inf
    elif trap == "v2":
        velocity["W2"][:, 1, 9] = np.inf
    elif trap == "w1":
        w["W1"][:, 3, 5] = np.inf
    st.set_stacked_weights(model, w)
    st.set_adam_state(model, 5000, momentum, velocity)


def zero_output(model) -> None:
    """Output 0 exactly zero in the first step, among rows of zero input (``mlp_epoch.cc``'s
    forward pass leaves those out, then sums a chunk of outputs with a zero among them again
    over every row): layer-2 units 0 and 1 the same, W3's rows 0 and 1 at +1 and -1 for
    output 0 and its other rows at 0, so that output 0 is a - a + 0 + ... = +0."""
    w = st.stacked_weights(model)
    w["W2"][:, :, 1] = w["W2"][:, :, 0]
    w["b2"][:, 1] = w["b2"][:, 0]
    w["W3"][:, :, 0] = 0.0
    w["W3"][:, 0, 0] = 1.0
    w["W3"][:, 1, 0] = -1.0
    st.set_stacked_weights(model, w)


def train(
    members: int,
    fused: bool,
    epochs: int = 3,
    steps: int = 30,
    extreme: bool = False,
    silent: bool = False,
    trap: str | None = None,
    zero: bool = False,
) -> list[bytes]:
    """Every weight and optimizer variable, then the epochs' losses, as bytes, after
    ``epochs`` epochs of ``steps`` (from :func:`extreme_moments` with ``extreme``, from
    :func:`silent_units` with ``silent``, and its ``trap``; with :func:`zero_output` with
    ``zero``)."""
    X, Y = cycles()
    if silent:
        X[:, 3] = 0.0
        X[::13, 3] = 0.2
    if trap == "w1":
        X[:, 3] = 0.0
    if trap == "y":
        Y[7, 100] = np.nan
    rng = np.random.default_rng(members)
    train_idx = np.stack([np.sort(rng.permutation(len(X))[:steps]) for _ in range(members)])
    orders = np.stack(
        [np.stack([rng.permutation(steps) for _ in range(members)]) for _ in range(epochs)]
    )
    rows = st.epoch_rows(train_idx, orders)
    model = st.compile_stacked(st.initial_stacked(range(members)), 0.001, steps)
    if extreme:
        extreme_moments(model)
    if silent:
        silent_units(model, trap)
    if zero:
        zero_output(model)
    scan = st.EpochScan(model, fused=fused)
    assert scan.fused is fused
    losses = scan.fit(X, Y, rows, steps)
    assert extreme or silent or np.all(losses[-1] < losses[0])  # it learns
    assert trap is None or np.isnan(losses[-1]).all()
    return [
        *(np.asarray(v.value).tobytes() for v in model.trainable_variables),
        *(np.asarray(v.value).tobytes() for v in model.optimizer.variables),
        losses.tobytes(),
    ]


@needs_kernel
@pytest.mark.parametrize("members", [2, 3, 4])
def test_fused_epoch_equals_keras_steps_bit_for_bit(members: int) -> None:
    fused, keras_update = train(members, True), train(members, False)
    assert len(fused) == len(keras_update) == 6 + 2 + 12 + 1
    for i, (a, b) in enumerate(zip(fused, keras_update, strict=True)):
        assert a == b, f"variable {i} differs"


@needs_kernel
def test_fused_epoch_equals_keras_steps_from_extreme_moments() -> None:
    fused, keras_update = train(3, True, epochs=2, extreme=True), train(3, False, 2, extreme=True)
    for i, (a, b) in enumerate(zip(fused, keras_update, strict=True)):
        assert a == b, f"variable {i} differs"


@needs_kernel
def test_fused_epoch_equals_keras_steps_with_a_zero_output() -> None:
    fused, keras_update = train(2, True, epochs=2, zero=True), train(2, False, 2, zero=True)
    for i, (a, b) in enumerate(zip(fused, keras_update, strict=True)):
        assert a == b, f"variable {i} differs"


@needs_kernel
def test_fused_epoch_equals_keras_steps_with_silent_rows() -> None:
    fused = train(2, True, epochs=2, steps=40, silent=True)
    keras_update = train(2, False, epochs=2, steps=40, silent=True)
    for i, (a, b) in enumerate(zip(fused, keras_update, strict=True)):
        assert a == b, f"variable {i} differs"


@needs_kernel
@pytest.mark.parametrize("trap", ["v3", "v2", "w1", "y"])
def test_rows_silent_but_for_one_value_give_nan_where_keras_does(trap: str) -> None:
    # NaN where Keras' update gives NaN (its sign and payload are XLA's business: the kernel
    # has never matched those), every other value bit for bit.
    fused = train(2, True, epochs=2, steps=40, silent=True, trap=trap)
    keras_update = train(2, False, epochs=2, steps=40, silent=True, trap=trap)
    for i, (a, b) in enumerate(zip(fused, keras_update, strict=True)):
        a, b = np.frombuffer(a, "float32"), np.frombuffer(b, "float32")
        nan = np.isnan(b)
        assert np.array_equal(np.isnan(a), nan), f"variable {i}: NaN elsewhere"
        assert a[~nan].tobytes() == b[~nan].tobytes(), f"variable {i} differs"


needs_avx512 = pytest.mark.skipif(
    not fused_adam.ISA_CPU["avx512"] <= fused_adam.cpu_flags(),
    reason="the CPU lacks AVX-512F or AVX-512DQ: only the AVX2 build runs here",
)


@needs_kernel
@needs_avx512
@pytest.mark.parametrize(
    "case",
    [
        dict(members=4),
        dict(members=3, epochs=2, extreme=True),
        dict(members=2, epochs=2, zero=True),
        dict(members=2, epochs=2, steps=40, silent=True),
    ],
    ids=["plain", "extreme", "zero", "silent"],
)
def test_avx512_build_gives_the_avx2_builds_bits(case: dict) -> None:
    # The default build on this CPU is AVX-512's (the tests above hold it to Keras' bits);
    # the AVX2 build, which CPUs without AVX-512 run, must give the same bits.
    assert fused_adam.isa() == "avx512"
    runs = {}
    for chosen in fused_adam.ISA_FLAGS:
        with fused_adam.kernel_from(instruction_set=chosen):
            runs[chosen] = train(fused=True, **case)
    for i, (a, b) in enumerate(zip(runs["avx2"], runs["avx512"], strict=True)):
        assert a == b, f"variable {i} differs"


def test_instruction_set_follows_the_cpu_and_the_switch(monkeypatch) -> None:
    avx2 = frozenset({"avx2", "fma"})
    monkeypatch.delenv(fused_adam.ISA_SWITCH, raising=False)
    assert fused_adam.isa(avx2) == "avx2"
    assert fused_adam.isa(avx2 | {"avx512f"}) == "avx2"  # AVX-512DQ too, for its extracts
    assert fused_adam.isa(avx2 | {"avx512f", "avx512dq"}) == "avx512"
    monkeypatch.setenv(fused_adam.ISA_SWITCH, "avx2")
    assert fused_adam.isa(avx2 | {"avx512f", "avx512dq"}) == "avx2"
    monkeypatch.setenv(fused_adam.ISA_SWITCH, "sse")
    with pytest.raises(ValueError, match=r"PAPERREPRO_KERNEL_ISA='sse': expected one of avx2, av"):
        fused_adam.isa()
    with pytest.raises(ValueError, match=r"instruction set 'neon': expected one of avx2, avx512"):
        fused_adam.build(instruction_set="neon")


UNITS = ((4, 16), (16, 48), (48, 240))  # Table 4's layers (n_in, n_out)
CONSTS = np.array(
    [0.1, 0.001, 1e-7, st.OUTPUT_GRADIENT_SCALE, np.float32(1) / np.float32(240)], "float32"
)


def random_state(rng, members: int = 2) -> list[tuple[np.ndarray, ...]]:
    """Every layer's w, m, v, b, mb, vb, random (moments nonzero, second moments >= 0)."""
    layers = []
    for n_in, n_out in UNITS:
        w, m = (rng.normal(0, 0.3, (members, n_in, n_out)).astype("float32") for _ in range(2))
        v = np.abs(rng.normal(0, 1e-3, (members, n_in, n_out))).astype("float32")
        b, mb = (rng.normal(0, 0.1, (members, n_out)).astype("float32") for _ in range(2))
        vb = np.abs(rng.normal(0, 1e-3, (members, n_out))).astype("float32")
        layers.append((w, m * 1e-2, v, b, mb * 1e-2, vb))
    return layers


def plain_step(layers, x, y, alpha: float):
    """One step of one member in numpy float32, every operation rounded alone (no FMA):
    the layers updated and the sample's loss."""
    f = np.float32
    c1, c2, eps, c, inv_n = (f(v) for v in CONSTS)
    a, p = [x], []
    for i, (w, *_, b, _mb, _vb) in enumerate(layers):
        p.append(a[-1] @ w + b)
        if i + 1 < len(layers):
            a.append(np.maximum(p[-1], f(0)))
    e = y - p[-1]
    d = [None] * len(layers)
    d[-1] = -(e * c)
    for i in range(len(layers) - 1, 0, -1):
        d[i - 1] = np.where(p[i - 1] > 0, layers[i][0] @ d[i], f(0)).astype("float32")
    out = []
    for i, (w, m, v, b, mb, vb) in enumerate(layers):
        new = []
        for x_, m_, v_, g in ((w, m, v, np.outer(a[i], d[i])), (b, mb, vb, d[i])):
            m_ = m_ + (g - m_) * c1
            v_ = v_ + (g * g - v_) * c2
            new.append((x_ - (m_ * f(alpha)) / (np.sqrt(v_) + eps), m_, v_))
        (w, m, v), (b, mb, vb) = new
        out.append((w, m, v, b, mb, vb))
    return out, f(np.sum(e * e) * inv_n)


def epoch(layers, X, Y, rows, alpha):
    """:func:`fused_adam.mlp_epoch` on copies of ``layers``: the layers and the losses."""
    out = [tuple(np.array(x) for x in layer) for layer in layers]
    losses = fused_adam.mlp_epoch(
        CONSTS,
        st.LOSS_REDUCTION,
        np.asarray(alpha, dtype="float32"),
        X,
        Y,
        np.asarray(rows, dtype="int32"),
        out,
    )
    return out, losses


@pytest.fixture
def one_step():
    """Eight cycles, a random state of two members and one step's rows: X, Y, layers, rows."""
    X, Y = cycles(8)
    return X, Y, random_state(np.random.default_rng(0)), np.array([[3, 5]])


@needs_kernel
def test_fused_epoch_differs_from_a_plain_ieee_step(one_step) -> None:
    # The kernel's sums and FMAs are XLA's: the same step with every operation rounded alone
    # (numpy) agrees to float32 rounding but moves the bits, so the bitwise test above has
    # teeth; and each member's step is its own.
    X, Y, layers, rows = one_step
    got, losses = epoch(layers, X, Y, rows, [1e-3])
    for k in range(2):
        member = [tuple(x[k] for x in layer) for layer in layers]
        want, loss = plain_step(member, X[rows[0, k]], Y[rows[0, k]], 1e-3)
        np.testing.assert_allclose(losses[k], loss, rtol=1e-5)
        for got_layer, want_layer in zip(got, want, strict=True):
            for g, w in zip(got_layer, want_layer, strict=True):
                np.testing.assert_allclose(g[k], w, rtol=1e-4, atol=1e-6)
        # The output kernel's first moment: XLA's FMAs move some of its bits.
        assert not np.array_equal(got[2][1][k], want[2][1])


@needs_kernel
def test_kernel_refuses_mismatched_shapes(one_step) -> None:
    X, Y, layers, rows = one_step
    bad = [layers[0], layers[1], (layers[2][0][:, :, :16], *layers[2][1:])]  # w of 16 outputs
    with pytest.raises(ValueError, match=r"expected layer 2's m .* of shape \(2, 48, 16\)"):
        epoch(bad, X, Y, rows, [1e-3])
    with pytest.raises(ValueError, match="a row index is out of range"):
        epoch(layers, X, Y, np.array([[3, 8]]), [1e-3])
    with pytest.raises(ValueError, match="expected 6 arrays per layer"):
        epoch([layers[0][:5], *layers[1:]], X, Y, rows, [1e-3])
    # Layers that do not chain: the kernel's own check.
    rng = np.random.default_rng(1)
    twelve = tuple(
        rng.random((2, 12, 48) if i < 3 else (2, 48)).astype("float32") for i in range(6)
    )
    with pytest.raises(ValueError, match="layers must chain"):
        epoch([layers[0], twelve, layers[2]], X, Y, rows, [1e-3])
    # Eight windows of 30 values cover 240 outputs, but the kernel sums eight values at a time.
    with pytest.raises(ValueError, match="windows must be eight of a multiple of 8 values"):
        fused_adam.mlp_epoch(CONSTS, (30, 0), np.ones(1, "float32"), X, Y,
                             rows.astype("int32"), layers)  # fmt: skip
    with pytest.raises(ValueError, match=r"expected alpha .* of shape \(1,\)"):
        epoch(layers, X, Y, rows, [1e-3, 1e-3])
    with pytest.raises(ValueError, match="expected X a C-contiguous numpy float32"):
        epoch(layers, X.astype("float64"), Y, rows, [1e-3])
    frozen = [tuple(np.array(x) for x in layer) for layer in layers]
    frozen[0][0].flags.writeable = False
    with pytest.raises(ValueError, match="expected layer 0's w a C-contiguous writable"):
        fused_adam.mlp_epoch(CONSTS, st.LOSS_REDUCTION, np.ones(1, "float32"), X, Y,
                             rows.astype("int32"), frozen)  # fmt: skip


@needs_kernel
def test_kernel_from_swaps_the_kernel_for_a_block(one_step, moved_kernel: Path) -> None:
    # Another version of the source (the first moment rounded twice) runs inside the block
    # and moves the bits; after it the loaded kernel is back, with Keras' bits.
    X, Y, layers, rows = one_step
    before, _ = epoch(layers, X, Y, rows, [1e-3])
    with fused_adam.kernel_from(moved_kernel):
        inside, _ = epoch(layers, X, Y, rows, [1e-3])
    after, _ = epoch(layers, X, Y, rows, [1e-3])
    assert not np.array_equal(inside[2][1], before[2][1])  # the output kernel's first moment
    for got, want in zip(after, before, strict=True):
        for x, y in zip(got, want, strict=True):
            assert x.tobytes() == y.tobytes()


@needs_kernel
def test_kernel_keeps_the_callers_floating_point_mode(one_step) -> None:
    # The kernel runs in XLA's mode (denormals flushed, as the extreme-moments test needs) and
    # gives the caller's mode back: numpy still makes a denormal after it.
    X, Y, layers, rows = one_step
    tiny = np.float32(1e-38)
    assert tiny * np.float32(0.01) != 0
    epoch(layers, X, Y, rows, [1e-3])
    assert tiny * np.float32(0.01) != 0


@needs_kernel
@pytest.mark.parametrize("learning_rate", [0.001, 0.01, 3e-4])
def test_step_sizes_equal_keras_under_xla(learning_rate: float) -> None:
    # EpochScan.alphas in numpy against Keras' Adam formula run by XLA (keras.ops in a jit),
    # for every step up to 2e5 (past it both betas' powers are below float32's epsilon) and
    # steps of long runs, float32 rounding of the step number included.
    import jax
    from keras import ops

    model = st.compile_stacked(st.initial_stacked(range(2)), learning_rate, 4)
    scan = st.EpochScan(model, fused=True)
    opt = model.optimizer

    @jax.jit
    def keras_alphas(iterations):  # keras.optimizers.Adam.update_step's alpha, per step
        t = ops.cast(iterations + 1, "float32")
        beta_1_power = ops.power(ops.cast(opt.beta_1, "float32"), t)
        beta_2_power = ops.power(ops.cast(opt.beta_2, "float32"), t)
        lr = ops.cast(opt.learning_rate, "float32")
        return lr * ops.sqrt(1 - beta_2_power) / (1 - beta_1_power)

    for start, steps in ((0, 200_000), (16_777_000, 1_000), (140_000_000, 1_000)):
        want = np.asarray(keras_alphas(np.arange(start, start + steps, dtype=np.int64)))
        got = scan.alphas(start, steps)
        assert got.dtype == np.float32
        assert np.array_equal(got, want), f"steps from {start}"


def test_trainer_uses_the_kernel_where_available() -> None:
    model = st.compile_stacked(st.initial_stacked(range(2)), 0.001, 4)
    assert st.EpochScan(model).fused is fused_adam.available()


def test_host_copy_is_an_equal_writable_copy_on_a_cache_line() -> None:
    import jax.numpy as jnp

    rng = np.random.default_rng(0)
    for x in (
        rng.normal(size=(4, 48, 240)).astype("float32"),
        jnp.asarray(rng.normal(size=(3, 16)).astype("float32")),  # a Keras variable's value
        np.asarray(5000, dtype=np.int64),  # Adam's iterations
    ):
        for _ in range(8):  # numpy's own start varies from array to array
            copy = fused_adam.host_copy(x)
            assert copy.ctypes.data % fused_adam.LINE == 0
            assert copy.dtype == np.asarray(x).dtype and copy.shape == np.shape(x)
            assert copy.flags.c_contiguous and copy.flags.writeable
            assert np.array_equal(copy, np.asarray(x))
            assert not np.shares_memory(copy, np.asarray(x))


@needs_kernel
def test_trainer_hands_the_kernel_line_aligned_state(monkeypatch) -> None:
    real, starts = fused_adam.mlp_epoch, []

    def spy(consts, reduction, alpha, X, Y, rows, layers):
        starts.extend(x.ctypes.data % fused_adam.LINE for layer in layers for x in layer)
        return real(consts, reduction, alpha, X, Y, rows, layers)

    monkeypatch.setattr(fused_adam, "mlp_epoch", spy)
    X, Y = cycles()
    model = st.compile_stacked(st.initial_stacked(range(3)), 0.001, 8)
    rows = st.epoch_rows(np.tile(np.arange(8), (3, 1)), np.tile(np.arange(8), (2, 3, 1)))
    st.fit_rows(model, X, Y, rows, 8)  # two epochs, three layers
    assert len(starts) == 2 * 3 * fused_adam.PER_LAYER and not any(starts)


@pytest.mark.parametrize(
    "optimizer",
    [
        lambda: keras.optimizers.Adam(amsgrad=True),
        lambda: keras.optimizers.Adam(keras.optimizers.schedules.ExponentialDecay(1e-3, 10, 0.9)),
        lambda: keras.optimizers.Adam(clipnorm=1.0),
        lambda: keras.optimizers.SGD(),
    ],
    ids=["amsgrad", "schedule", "clipnorm", "sgd"],
)
def test_other_optimizers_refuse_the_kernel(optimizer) -> None:
    model = st.initial_stacked(range(2))
    model.compile(optimizer=optimizer(), loss=st.member_mse_sum)
    assert st.EpochScan(model).fused is False
    with pytest.raises(ValueError, match="not Keras' plain Adam"):
        st.EpochScan(model, fused=True)


@needs_kernel
def test_build_is_made_once_and_atomically(tmp_path: Path) -> None:
    first = fused_adam.build(tmp_path)
    assert fused_adam.build(tmp_path) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.name]  # no temporary left


def test_missing_compiler_is_a_one_line_error(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("CXX", "no-such-c++")
    with pytest.raises(fused_adam.FusedAdamUnavailable, match=r"no C\+\+ compiler: 'no-such-c"):
        fused_adam.build(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_another_loss_refuses_the_kernel() -> None:
    # The kernel recomputes the output bias's gradient as member_mse_sum's: another loss
    # must run Keras' update.
    model = st.initial_stacked(range(2))
    model.compile(optimizer=keras.optimizers.Adam(), loss="mean_absolute_error")
    assert st.EpochScan(model).fused is False
    with pytest.raises(ValueError, match="multiples of 8 units and the member_mse_sum loss"):
        st.EpochScan(model, fused=True)


def test_compiler_error_is_one_line_and_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    fake = tmp_path / "fake-c++"
    fake.write_text(
        textwrap.dedent(
            """\
            #!/bin/sh
            if [ "$1" = --version ]; then echo "fake c++ 1.0"; exit 0; fi
            # gcc names the function first; its type is no error.
            echo "mlp_epoch.cc: In function 'xla::ffi::Error Impl()':" >&2
            echo "mlp_epoch.cc:1:1: error: no such header" >&2
            exit 1
            """
        )
    )
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    out = tmp_path / "cache"
    with pytest.raises(fused_adam.FusedAdamUnavailable) as err:
        fused_adam.build(out)
    message = "fake-c++ failed on mlp_epoch.cc: mlp_epoch.cc:1:1: error: no such header"
    assert str(err.value) == message
    assert list(out.iterdir()) == []


def test_switch_off_runs_keras_update() -> None:
    code = (
        "from paperrepro.learning.backend import configure; configure('jax', 1); "
        "from paperrepro.learning import fused_adam; print(fused_adam.describe())"
    )
    env = {**os.environ, fused_adam.SWITCH: "0"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert done.stdout.strip() == (
        "Training step: Keras' stateless_call and stateless_apply "
        "(fused kernel unavailable: PAPERREPRO_FUSED_ADAM=0)"
    )
