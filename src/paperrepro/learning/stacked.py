"""K independent Table-4 MLPs trained as one Keras model, one sample per member per step.

With batch size 1 the cost of training one small MLP is per-step overhead, so the folds of
one joint are stacked: member k has its own weights W1[k] (4, 16), b1[k], W2[k] (16, 48),
b2[k], W3[k] (48, 240), b3[k], and the stacked model maps x (batch, K, 4) (m) to
(batch, K, 240) (rad) with batched ``keras.ops.einsum``; member k only ever sees column k.

The members stay mathematically independent:

- the loss of a step is the *sum* over members of each member's mean squared error over its
  240 outputs (rad^2), so d loss / d theta_k is exactly member k's own MSE gradient;
- Adam (Keras defaults, no clipping, no weight decay, no EMA) is elementwise, and its step
  count is shared, so each member follows the same updates as if trained alone.

``tests/learning/test_trainer.py`` checks this against K separate ``model.fit(batch_size=1,
shuffle=False)`` runs. Each step feeds one sample to every member (``batch_size`` 1): an epoch
is laid out as ``xs (steps, K, 4)``, ``ys (steps, K, 240)`` with member k's own permutation of
its own training fold in column k. On JAX :class:`EpochScan` runs each epoch as one compiled
``lax.scan`` of Keras' stateless API, gathering each step's samples on the device (the rows
of :func:`epoch_rows`); on TensorFlow (and for one member) :class:`EpochBlocks` serves the
laid-out epoch to ``fit``, one epoch per execution (``steps_per_execution`` = steps per
epoch, ``jit_compile=True``).

Import this module only after :func:`paperrepro.learning.backend.configure`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import keras
import numpy as np
from keras import ops
from keras.src.trainers.data_adapters.data_adapter import DataAdapter

from paperrepro.learning import fused_adam
from paperrepro.learning.model import (
    ACTIVATIONS,
    INPUTS,
    OUTPUTS,
    UNITS,
    adam,
    compile_table4,
    table4_model,
)
from paperrepro.learning.state import WEIGHT_NAMES

# d(loss)/d(y_pred) = -(y - y_pred) * OUTPUT_GRADIENT_SCALE for member_mse_sum: the square's 2
# times the mean's 1/240 as float32 computes it (the constant XLA folds into the gradient; the
# fused update recomputes the output bias's gradient with it, tests/learning/test_fused_adam.py).
OUTPUT_GRADIENT_SCALE = float(np.float32(2) * (np.float32(1) / np.float32(OUTPUTS)))
# XLA sums a sample's 240 squared errors in windows of 32, zero-padded by 8 at both ends
# (its reduce-window), then the windows' sums: the fused epoch does the same.
LOSS_REDUCTION = (32, 8)


@keras.saving.register_keras_serializable(package="paperrepro")
class StackedDense(keras.layers.Layer):
    """``members`` independent Dense layers: (batch, K, n_in) -> (batch, K, units)."""

    def __init__(self, members: int, units: int, activation=None, **kwargs):
        super().__init__(**kwargs)
        self.members = int(members)
        self.units = int(units)
        self.activation = keras.activations.get(activation)

    def build(self, input_shape):
        n_in = int(input_shape[-1])
        self.kernel = self.add_weight(
            name="kernel", shape=(self.members, n_in, self.units), initializer="zeros"
        )
        self.bias = self.add_weight(
            name="bias", shape=(self.members, self.units), initializer="zeros"
        )

    def call(self, x):
        y = ops.einsum("bki,kio->bko", x, self.kernel)
        return self.activation(ops.add(y, self.bias))

    def compute_output_shape(self, input_shape):
        return (*input_shape[:-1], self.units)

    def get_config(self):
        return {
            **super().get_config(),
            "members": self.members,
            "units": self.units,
            "activation": keras.activations.serialize(self.activation),
        }


def member_mse_sum(y_true, y_pred):
    """Per sample: the sum over members of each member's MSE over its outputs (rad^2).

    The same expression as ``keras.losses.mean_squared_error`` per member, then summed.
    """
    y_pred = ops.convert_to_tensor(y_pred)
    y_true = ops.cast(y_true, y_pred.dtype)
    return ops.sum(ops.mean(ops.square(y_true - y_pred), axis=-1), axis=-1)


class MemberMSE(keras.metrics.Metric):
    """Running mean over the epoch's samples of each member's MSE: a (K,) result (rad^2)."""

    def __init__(self, members: int, name: str = "member_mse", **kwargs):
        super().__init__(name=name, **kwargs)
        self.members = int(members)
        self.total = self.add_variable(shape=(self.members,), initializer="zeros", name="total")
        self.count = self.add_variable(shape=(), initializer="zeros", name="count")

    def update_state(self, y_true, y_pred, sample_weight=None):
        y_pred = ops.convert_to_tensor(y_pred)
        y_true = ops.cast(y_true, y_pred.dtype)
        per_sample = ops.mean(ops.square(y_true - y_pred), axis=-1)  # (batch, K)
        self.total.assign_add(ops.sum(per_sample, axis=0))
        self.count.assign_add(ops.cast(ops.shape(per_sample)[0], self.count.dtype))

    def result(self):
        return ops.divide_no_nan(self.total, self.count)

    def reset_state(self):
        self.total.assign(ops.zeros((self.members,), dtype=self.total.dtype))
        self.count.assign(ops.zeros((), dtype=self.count.dtype))

    def get_config(self):
        return {**super().get_config(), "members": self.members}


def stacked_model(members: int) -> keras.Model:
    """An uncompiled stacked model of ``members`` Table-4 MLPs (all weights zero)."""
    if members < 1:
        raise ValueError(f"members={members}: expected at least 1")
    x = inputs = keras.Input(shape=(members, INPUTS), name="SG")
    for i, (units, activation) in enumerate(zip(UNITS, ACTIVATIONS, strict=True)):
        x = StackedDense(members, units, activation, name=f"stacked{i + 1}")(x)
    return keras.Model(inputs, x, name=f"stacked{members}")


def members_of(model: keras.Model) -> int:
    """The number of members K of a stacked model."""
    return int(model.input_shape[1])


def stacked_weights(model: keras.Model) -> dict[str, np.ndarray]:
    """The stacked weights by name: W1 (K, 4, 16), b1 (K, 16), ..., b3 (K, 240)."""
    return dict(zip(WEIGHT_NAMES, model.get_weights(), strict=True))


def set_stacked_weights(model: keras.Model, weights: dict[str, np.ndarray]) -> None:
    """Set the stacked weights from a dict as returned by :func:`stacked_weights`."""
    model.set_weights([np.asarray(weights[name], dtype="float32") for name in WEIGHT_NAMES])


def from_members(models: Sequence[keras.Model]) -> keras.Model:
    """A stacked model whose member k has the weights of the Table-4 model ``models[k]``."""
    per_member = [m.get_weights() for m in models]
    model = stacked_model(len(models))
    model.set_weights([np.stack(ws) for ws in zip(*per_member, strict=True)])
    return model


def initial_stacked(seeds: Sequence[int]) -> keras.Model:
    """A stacked model whose member k is a fresh ``table4_model(seeds[k])``."""
    return from_members([table4_model(s) for s in seeds])


def member_weights(model: keras.Model, k: int) -> list[np.ndarray]:
    """Member ``k``'s weights in Table-4 order (for ``table4_model(...).set_weights``)."""
    return [w[k] for w in model.get_weights()]


def compile_stacked(
    model: keras.Model,
    learning_rate: float,
    steps_per_execution: int,
    optimizer_name: str | None = None,
) -> keras.Model:
    """Compile with Adam (Keras defaults), the member-summed MSE, per-member MSE logs.

    ``jit_compile=True`` on both backends, ``steps_per_execution`` steps per compiled call;
    ``optimizer_name`` as for :func:`paperrepro.learning.model.adam`.
    """
    model.compile(
        optimizer=adam(learning_rate, optimizer_name),
        loss=member_mse_sum,
        metrics=[MemberMSE(members_of(model))],
        jit_compile=True,
        steps_per_execution=int(steps_per_execution),
    )
    model.optimizer.build(model.trainable_variables)
    return model


# --------------------------------------------------------------------------- optimizer state


def _adam_layout(model: keras.Model) -> tuple[int, list[int], list[int]]:
    """Where Adam keeps its step count and moments in ``optimizer.variables``.

    Returns the index of ``optimizer.iterations`` and, per weight in ``WEIGHT_NAMES`` order,
    the index of its first moment and of its second. Keras names a moment after its weight
    (``{weight.path with / as _}_momentum`` and ``_velocity``, the documented pattern of
    ``add_variable_from_reference``); a Keras that lays them out otherwise is an error here,
    not a silent mix-up.
    """
    opt = model.optimizer
    if not opt.built:
        opt.build(model.trainable_variables)
    variables = opt.variables
    by_name = {v.name: i for i, v in enumerate(variables)}
    steps = [i for i, v in enumerate(variables) if v is opt.iterations]
    firsts, seconds = [], []
    for weight in model.trainable_variables:
        ref = weight.path.replace("/", "_")
        for slot, found in (("momentum", firsts), ("velocity", seconds)):
            if f"{ref}_{slot}" not in by_name:
                raise RuntimeError(
                    f"optimizer {opt.name!r} has no variable {ref}_{slot}: expected Adam's "
                    f"moments named after the weights (Keras {keras.__version__})"
                )
            found.append(by_name[f"{ref}_{slot}"])
    if len(steps) != 1 or len(firsts) != len(WEIGHT_NAMES):
        raise RuntimeError(
            f"optimizer {opt.name!r}: expected one step counter and moments of "
            f"{len(WEIGHT_NAMES)} weights, found {len(steps)} and {len(firsts)}"
        )
    return steps[0], firsts, seconds


def adam_state(model: keras.Model) -> tuple[int, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Adam's step count and first and second moments by weight name (shapes of the weights).

    Read through Keras' public optimizer API (``save_own_variables``, ``variables``).
    """
    store: dict[str, np.ndarray] = {}
    model.optimizer.save_own_variables(store)
    step, firsts, seconds = _adam_layout(model)
    momentum = {n: np.asarray(store[str(i)]) for n, i in zip(WEIGHT_NAMES, firsts, strict=True)}
    velocity = {n: np.asarray(store[str(i)]) for n, i in zip(WEIGHT_NAMES, seconds, strict=True)}
    return int(store[str(step)]), momentum, velocity


def set_adam_state(
    model: keras.Model,
    iterations: int,
    momentum: dict[str, np.ndarray],
    velocity: dict[str, np.ndarray],
) -> None:
    """Restore Adam's state as :func:`adam_state` returns it (other variables kept as they are).

    Written through ``save_own_variables`` / ``load_own_variables``, each value cast to its
    variable's dtype (float32 moments, Keras' integer step counter).
    """
    opt = model.optimizer
    step, firsts, seconds = _adam_layout(model)
    store: dict[str, np.ndarray] = {}
    opt.save_own_variables(store)
    values = {step: iterations}
    for name, i, j in zip(WEIGHT_NAMES, firsts, seconds, strict=True):
        values[i], values[j] = momentum[name], velocity[name]
    for i, value in values.items():
        current = store[str(i)]
        value = np.asarray(value, dtype=current.dtype)
        if value.shape != current.shape:
            raise ValueError(
                f"{opt.variables[i].name} of shape {value.shape}: expected {current.shape}"
            )
        store[str(i)] = value
    opt.load_own_variables(store)


def member_model(
    weights: Sequence[np.ndarray],
    iterations: int,
    momentum: dict[str, np.ndarray],
    velocity: dict[str, np.ndarray],
    learning_rate: float = 0.001,
    optimizer_name: str | None = None,
) -> keras.Sequential:
    """One member as a plain compiled Table-4 model with its trained weights and Adam state.

    ``weights`` in Table-4 order (W1 (4, 16), b1 (16,), ...), the moments by weight name with
    the same shapes. The result is what training that member alone would have left: ready for
    ``keras.saving.save_model`` (``.keras``) and loadable without this module.
    ``optimizer_name`` as for :func:`paperrepro.learning.model.adam`.
    """
    member = compile_table4(table4_model(0), learning_rate, optimizer_name=optimizer_name)
    member.set_weights([np.asarray(w, dtype="float32") for w in weights])
    set_adam_state(member, iterations, momentum, velocity)
    return member


def extract_member(model: keras.Model, k: int, learning_rate: float = 0.001) -> keras.Sequential:
    """Member ``k`` of a compiled stacked model as :func:`member_model` builds it."""
    iterations, momentum, velocity = adam_state(model)
    return member_model(
        member_weights(model, k),
        iterations,
        {name: m[k] for name, m in momentum.items()},
        {name: v[k] for name, v in velocity.items()},
        learning_rate,
    )


# --------------------------------------------------------------------------- data


def epoch_rows(train_idx: np.ndarray, orders: np.ndarray) -> np.ndarray:
    """The rows of the cycles each step feeds each member: (E * n_train, K) integers.

    ``train_idx`` (K, n_train): member k's training rows; ``orders`` (E, K, n_train): member
    k's permutation of its fold in each of E epochs. Step e * n_train + s feeds member k the
    row ``train_idx[k, orders[e, k, s]]``.
    """
    epochs, members, n_train = orders.shape
    if train_idx.shape != (members, n_train):
        raise ValueError(
            f"train_idx has shape {train_idx.shape}: expected {(members, n_train)} from orders"
        )
    rows = np.take_along_axis(train_idx[None], orders, axis=2)  # (E, K, n_train)
    return rows.transpose(0, 2, 1).reshape(epochs * n_train, members)


def epoch_layout(
    X: np.ndarray, Y: np.ndarray, train_idx: np.ndarray, orders: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Lay out epochs for the stacked model.

    ``X`` (n, 4) m, ``Y`` (n, 240) rad; ``train_idx`` and ``orders`` as for
    :func:`epoch_rows`. Returns ``xs`` (E * n_train, K, 4) and ``ys`` (E * n_train, K, 240),
    float32: ``X`` and ``Y`` at :func:`epoch_rows`.
    """
    rows = epoch_rows(train_idx, orders)
    return X[rows].astype("float32"), Y[rows].astype("float32")


class EpochBlocks(DataAdapter):
    """Batches of one sample per member (batch size 1), a whole epoch per execution.

    Keras' array adapter slices and re-stacks every one-sample batch in Python (about 15 us
    a step); this adapter hands ``fit`` each execution's ``steps`` batches already stacked,
    ``(steps, 1, K, 4)`` and ``(steps, 1, K, 240)``, which is what the array adapter would
    build. The batches, their order and their size are unchanged. ``fit`` takes a
    ``DataAdapter`` as its ``x`` as is; the base class is Keras-internal (``keras.src``), so
    this depends on the pinned Keras (3.16). On TensorFlow it serves ``tf.data`` batches of 1.
    """

    def __init__(self, xs: np.ndarray, ys: np.ndarray, steps_per_execution: int):
        if len(xs) != len(ys):
            raise ValueError(f"xs has {len(xs)} steps and ys {len(ys)}: expected the same")
        if len(xs) % steps_per_execution:
            raise ValueError(
                f"{len(xs)} steps: expected a multiple of steps_per_execution={steps_per_execution}"
            )
        self.xs = np.ascontiguousarray(xs, dtype="float32")
        self.ys = np.ascontiguousarray(ys, dtype="float32")
        self.steps_per_execution = int(steps_per_execution)

    def _singles(self):
        for i in range(len(self.xs)):
            yield self.xs[i : i + 1], self.ys[i : i + 1]

    def get_numpy_iterator(self):
        return self._singles()

    def get_jax_iterator(self, super_batch=None):
        if not super_batch:
            return self._singles()
        if super_batch != self.steps_per_execution:
            raise ValueError(
                f"super_batch={super_batch}: expected steps_per_execution="
                f"{self.steps_per_execution}"
            )
        return self._blocks()

    def _blocks(self):
        s = self.steps_per_execution
        for start in range(0, len(self.xs), s):
            yield self.xs[start : start + s, None], self.ys[start : start + s, None]

    def get_tf_dataset(self):
        import tensorflow as tf

        return tf.data.Dataset.from_tensor_slices((self.xs, self.ys)).batch(1)

    @property
    def num_batches(self):
        return len(self.xs)

    @property
    def batch_size(self):
        return 1

    @property
    def has_partial_batch(self):
        return False

    @property
    def partial_batch_size(self):
        return None


class _EpochLosses(keras.callbacks.Callback):
    """Collects each epoch's per-member mean training loss and reports it."""

    def __init__(self, on_epoch=None):
        super().__init__()
        self.losses: list[np.ndarray] = []
        self.on_epoch = on_epoch

    def on_epoch_end(self, epoch, logs=None):
        loss = np.asarray(logs["member_mse"], dtype=np.float64).reshape(-1)
        self.losses.append(loss)
        if self.on_epoch is not None:
            self.on_epoch(epoch + 1, loss)


def _check_steps(model: keras.Model, steps: int, steps_per_epoch: int) -> int:
    epochs = steps // steps_per_epoch
    if epochs * steps_per_epoch != steps or epochs < 1:
        raise ValueError(
            f"{steps} steps: expected a positive multiple of steps_per_epoch={steps_per_epoch}"
        )
    if model.steps_per_execution != steps_per_epoch:
        raise ValueError(
            f"model compiled with steps_per_execution={model.steps_per_execution}: "
            f"expected steps_per_epoch={steps_per_epoch}"
        )
    return epochs


def fit_epochs(
    model: keras.Model,
    xs: np.ndarray,
    ys: np.ndarray,
    steps_per_epoch: int,
    initial_epoch: int = 0,
    on_epoch=None,
) -> np.ndarray:
    """Train a compiled stacked model on consecutive epochs laid out by :func:`epoch_layout`.

    ``xs`` (E * steps_per_epoch, K, 4) and ``ys`` (E * steps_per_epoch, K, 240) hold E epochs;
    they run as Keras epochs ``initial_epoch + 1 .. initial_epoch + E``, batch size 1, no
    shuffling. ``on_epoch(epoch, losses)`` is called after each with the epoch number and
    the (K,) mean training losses (rad^2). Returns those losses, (E, K).
    :func:`fit_rows` is the same without the laid-out copies.
    """
    _check_steps(model, len(xs), steps_per_epoch)
    steps, members = xs.shape[:2]
    rows = np.arange(steps * members).reshape(steps, members)
    return fit_rows(
        model,
        np.reshape(xs, (steps * members, -1)),
        np.reshape(ys, (steps * members, -1)),
        rows,
        steps_per_epoch,
        initial_epoch,
        on_epoch,
    )


def fit_rows(
    model: keras.Model,
    X: np.ndarray,
    Y: np.ndarray,
    rows: np.ndarray,
    steps_per_epoch: int,
    initial_epoch: int = 0,
    on_epoch=None,
) -> np.ndarray:
    """:func:`fit_epochs` of ``xs = X[rows]``, ``ys = Y[rows]``, each step gathered as it runs.

    ``X`` (n, 4) m and ``Y`` (n, 240) rad, float32; ``rows`` (E * steps_per_epoch, K) as
    :func:`epoch_rows` returns. Returns the (E, K) losses (rad^2).

    On JAX the epochs of a model of two or more members run in :class:`EpochScan` (Keras'
    stateless API in one compiled ``lax.scan`` per epoch, gathering each step's rows from
    ``X`` and ``Y`` on the device), which gives ``fit``'s weights, Adam state and losses bit
    for bit; a one-member model (the final model) and TensorFlow run in ``model.fit`` of
    the laid-out epochs: for one member XLA rounds the first epoch's mean loss of the scan
    one ulp away from ``fit``'s (its weights are the same), and the final model's files
    stay as they were.
    """
    epochs = _check_steps(model, len(rows), steps_per_epoch)
    if keras.backend.backend() == "jax" and members_of(model) > 1:
        return EpochScan.of(model).fit(X, Y, rows, steps_per_epoch, initial_epoch, on_epoch)
    record = _EpochLosses(on_epoch)
    model.fit(
        EpochBlocks(X[rows].astype("float32"), Y[rows].astype("float32"), steps_per_epoch),
        epochs=initial_epoch + epochs,
        initial_epoch=initial_epoch,
        steps_per_epoch=steps_per_epoch,
        shuffle=False,
        verbose=0,
        callbacks=[record],
    )
    return np.stack(record.losses)


class EpochScan:
    """A compiled stacked model's training epochs on JAX, one ``lax.scan`` per epoch.

    What Keras' ``fit`` runs per step, without what this trainer does not use: the
    forward pass by ``model.stateless_call``, the gradient of the member-summed MSE by
    ``jax.value_and_grad``, the update by ``optimizer.stateless_apply``, and each member's
    running squared error as :class:`MemberMSE` sums it (float32, before the update). No
    loss tracker, no per-epoch ``fit`` set-up, no epochs laid out on the host: each step
    gathers its samples from the cycles ``X``, ``Y`` on the device. The weights and Adam's
    variables stay on the device from epoch to epoch, and go back into the Keras variables
    once at the end of :meth:`fit`. The arithmetic of a step is Keras' own, so
    the result equals ``fit`` bit for bit (``tests/learning/test_trainer.py``).

    With ``fused`` (default: where :mod:`~paperrepro.learning.fused_adam` can be had, for
    Table 4's models with Keras' plain Adam) each epoch runs in one call of that module's
    compiled kernel instead, on host copies of the weights and Adam's variables, its step
    sizes computed by :meth:`alphas` as Keras' step computes them: the same bits
    (``tests/learning/test_fused_adam.py``), 5.9 against 10.0 us per member-step, and no
    XLA program to trace or compile.
    """

    def __init__(self, model: keras.Model, fused: bool | None = None):
        import jax

        self.model = model
        self.members = members_of(model)
        if not model.optimizer.built:
            model.optimizer.build(model.trainable_variables)
        if fused is None:
            fused = fused_adam.available() and _plain_adam(model.optimizer) and _fusable(model)
        elif fused:
            if not _plain_adam(model.optimizer):
                raise ValueError("fused epoch: the model's optimizer is not Keras' plain Adam")
            if not _fusable(model):
                raise ValueError(
                    "fused epoch: expected ReLU hidden layers, a linear output of "
                    f"{OUTPUTS} units, multiples of 8 units and the member_mse_sum loss"
                )
            reason = fused_adam.status()
            if reason is not None:
                raise fused_adam.FusedAdamUnavailable(reason)
        self.fused = bool(fused)
        if self.fused:
            self._dense = [layer for layer in model.layers if isinstance(layer, StackedDense)]
            weights = [w for layer in self._dense for w in (layer.kernel, layer.bias)]
            if [id(w) for w in weights] != [id(w) for w in model.trainable_variables]:
                raise ValueError("fused epoch: expected the weights of StackedDense layers only")
            self._layout = _adam_layout(model)
            names = [v.name for v in model.optimizer.variables]
            self._lr = names.index("learning_rate")
        # The scan: nothing donated, so that the Keras variables' own values start the first
        # epoch without a copy of each (20 small programs to compile a job).
        self._epoch = None if self.fused else jax.jit(self._scan)

    @classmethod
    def of(cls, model: keras.Model) -> EpochScan:
        """The (cached) epoch scan of ``model`` (the scan of Keras' step compiled once per
        epoch length)."""
        scan = getattr(model, "_paperrepro_epoch_scan", None)
        if scan is None:
            scan = cls(model)
            model._paperrepro_epoch_scan = scan
        return scan

    def _loss(self, trainable, x, y):
        y_pred, _ = self.model.stateless_call(trainable, [], x, training=True)
        # Keras' "sum_over_batch_size" of one sample: the sample's loss itself.
        return ops.sum(member_mse_sum(y, y_pred)), y_pred

    def _step(self, data, carry, rows):
        import jax

        X, Y = data
        trainable, optimizer, total = carry
        # This step's batch of one sample per member, (1, K, 4) m and (1, K, 240) rad:
        # gathered here, so no epoch is ever laid out on the host (45 ms an epoch).
        x, y = X[rows][None], Y[rows][None]
        (_, y_pred), grads = jax.value_and_grad(self._loss, has_aux=True)(trainable, x, y)
        trainable, optimizer = self.model.optimizer.stateless_apply(optimizer, grads, trainable)
        total = total + ops.sum(ops.mean(ops.square(y - y_pred), axis=-1), axis=0)
        return (trainable, optimizer, total), None

    def alphas(self, iterations: int, steps: int) -> np.ndarray:
        """Adam's step size of each of ``steps`` steps after ``iterations``, float32, as
        ``keras.optimizers.Adam`` computes it under XLA: ``lr * sqrt(1 - beta_2^t) / (1 -
        beta_1^t)``, t = iterations + 1, ..., in float32. numpy's float32 powers are XLA's but
        where XLA flushes a denormal power to zero, and there ``1 - power`` is 1 either way
        (``tests/learning/test_fused_adam.py`` checks every t up to 2 x 10^5, past which both
        betas' powers are below float32's epsilon, and runs of t beyond)."""
        opt = self.model.optimizer
        f = np.float32
        t = (np.int64(iterations) + 1 + np.arange(steps, dtype=np.int64)).astype(f)
        lr = f(np.asarray(opt.variables[self._lr].value))
        with np.errstate(under="ignore"):
            beta_1_power = np.power(f(opt.beta_1), t)
            beta_2_power = np.power(f(opt.beta_2), t)
        return (lr * np.sqrt(f(1) - beta_2_power)) / (f(1) - beta_1_power)

    def _fit_fused(self, X, Y, rows, steps_per_epoch, initial_epoch, on_epoch) -> np.ndarray:
        """:meth:`fit` in :func:`fused_adam.mlp_epoch`, an epoch a call, on host copies of
        the weights and Adam's variables (written back at the end)."""
        import jax

        model, opt = self.model, self.model.optimizer
        step, firsts, seconds = self._layout
        epochs = len(rows) // steps_per_epoch
        X = np.ascontiguousarray(X, dtype=np.float32)
        Y = np.ascontiguousarray(Y, dtype=np.float32)
        rows = np.ascontiguousarray(rows, dtype=np.int32)
        trainable = [fused_adam.host_copy(v.value) for v in model.trainable_variables]
        optimizer = [fused_adam.host_copy(v.value) for v in opt.variables]
        constants = (1 - opt.beta_1, 1 - opt.beta_2, opt.epsilon, OUTPUT_GRADIENT_SCALE)
        consts = np.array([*constants, np.float32(1) / OUTPUTS], dtype=np.float32)

        def state(i):  # weight i and its moments
            return trainable[i], optimizer[firsts[i]], optimizer[seconds[i]]

        layers = [(*state(2 * i), *state(2 * i + 1)) for i in range(len(self._dense))]
        losses, reciprocal = [], np.float32(1) / np.float32(steps_per_epoch)
        for e in range(epochs):
            alpha = self.alphas(int(optimizer[step]), steps_per_epoch)
            steps = rows[e * steps_per_epoch : (e + 1) * steps_per_epoch]
            total = fused_adam.mlp_epoch(consts, LOSS_REDUCTION, alpha, X, Y, steps, layers)
            optimizer[step] = optimizer[step] + steps_per_epoch
            # MemberMSE's result, the float32 sum over the epoch's steps divided by their count,
            # which XLA computes as a product with the count's reciprocal.
            losses.append((total * reciprocal).astype(np.float64))
            if on_epoch is not None:
                on_epoch(initial_epoch + e + 1, losses[-1])
        # Onto the device in one call (a call per variable costs about twice as much).
        variables = [*model.trainable_variables, *opt.variables]
        values = jax.device_put([*trainable, *optimizer])
        for variable, value in zip(variables, values, strict=True):
            variable.assign(value)
        return np.stack(losses)

    def _scan(self, trainable, optimizer, X, Y, rows):
        import jax

        total = ops.zeros((self.members,), dtype="float32")
        (trainable, optimizer, total), _ = jax.lax.scan(
            functools.partial(self._step, (X, Y)), (trainable, optimizer, total), rows
        )
        # MemberMSE's result: the float32 sum over the epoch's steps divided by their count.
        return trainable, optimizer, total / ops.cast(rows.shape[0], "float32")

    def fit(self, X, Y, rows, steps_per_epoch, initial_epoch=0, on_epoch=None) -> np.ndarray:
        """As :func:`fit_rows` (its checks done); the (E, K) losses, rad^2."""
        import jax.numpy as jnp

        if self.fused:
            return self._fit_fused(X, Y, rows, steps_per_epoch, initial_epoch, on_epoch)
        model = self.model
        epochs = len(rows) // steps_per_epoch
        X, Y = jnp.asarray(X, "float32"), jnp.asarray(Y, "float32")
        # One epoch's rows per call: the same shapes every time, so the scan compiles once
        # per epoch length, whatever the number of epochs of a chunk.
        rows = np.asarray(rows, dtype=np.int32)
        trainable = [v.value for v in model.trainable_variables]
        optimizer = [v.value for v in model.optimizer.variables]
        losses = []
        for e in range(epochs):
            steps = rows[e * steps_per_epoch : (e + 1) * steps_per_epoch]
            trainable, optimizer, loss = self._epoch(trainable, optimizer, X, Y, steps)
            losses.append(np.asarray(loss, dtype=np.float64))
            if on_epoch is not None:
                on_epoch(initial_epoch + e + 1, losses[-1])
        for variable, value in zip(model.trainable_variables, trainable, strict=True):
            variable.assign(value)
        for variable, value in zip(model.optimizer.variables, optimizer, strict=True):
            variable.assign(value)
        return np.stack(losses)


def _fusable(model: keras.Model) -> bool:
    """Whether ``model`` is what the fused epoch computes: StackedDense layers only, ReLU
    hidden layers and a linear output of :data:`OUTPUTS` units, every layer's units a multiple
    of 8, trained on :func:`member_mse_sum` (the output's gradient -(y - y_pred) *
    OUTPUT_GRADIENT_SCALE)."""
    dense = [layer for layer in model.layers if isinstance(layer, StackedDense)]
    layers = [layer for layer in model.layers if not isinstance(layer, keras.layers.InputLayer)]
    return (
        bool(dense)
        and dense == layers
        and all(layer.activation is keras.activations.relu for layer in dense[:-1])
        and dense[-1].activation is keras.activations.linear
        and dense[-1].units == OUTPUTS
        and all(layer.units % 8 == 0 for layer in dense)
        and getattr(model, "loss", None) is member_mse_sum
    )


def _plain_adam(optimizer) -> bool:
    """Whether ``optimizer`` is Keras' Adam with nothing but its update (what the fused
    kernel computes): a learning rate held in a variable (no schedule), no AMSGrad, weight
    decay, clipping, EMA or gradient accumulation."""
    return (
        type(optimizer) is keras.optimizers.Adam
        and any(v.name == "learning_rate" for v in optimizer.variables)
        and not optimizer.amsgrad
        and optimizer.weight_decay is None
        and optimizer.clipnorm is None
        and optimizer.clipvalue is None
        and optimizer.global_clipnorm is None
        and not optimizer.use_ema
        and not optimizer.gradient_accumulation_steps
    )


def predict_members(model: keras.Model, xs: np.ndarray) -> np.ndarray:
    """Outputs (n, K, 240) rad of every member for inputs ``xs`` (n, K, 4) m, in one call."""
    return np.asarray(ops.convert_to_numpy(model(np.asarray(xs, dtype="float32"))))


__all__ = [
    "WEIGHT_NAMES",
    "EpochBlocks",
    "EpochScan",
    "MemberMSE",
    "StackedDense",
    "adam_state",
    "compile_stacked",
    "epoch_layout",
    "epoch_rows",
    "extract_member",
    "fit_epochs",
    "fit_rows",
    "from_members",
    "initial_stacked",
    "member_model",
    "member_mse_sum",
    "member_weights",
    "members_of",
    "predict_members",
    "set_adam_state",
    "set_stacked_weights",
    "stacked_model",
    "stacked_weights",
]
