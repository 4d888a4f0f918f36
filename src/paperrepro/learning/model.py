"""The per-joint MLP of Table 4 and its training setup.

Input (S_x, S_y, G_x, G_y) in m; Dense 16 ReLU, Dense 48 ReLU, Dense 240 linear (the joint's
240 targets of one cycle, rad); every kernel ``he_uniform``, every bias zero; 12,656
parameters. Trained with Adam at Keras' defaults (learning rate 0.001, beta_1 0.9, beta_2
0.999, epsilon 1e-7, no clipping, no weight decay) on the mean squared error (rad^2), batch
size 1.

Import this module only after :func:`paperrepro.learning.backend.configure`.
"""

from __future__ import annotations

import keras
import numpy as np

INPUTS, HIDDEN, OUTPUTS = 4, (16, 48), 240
UNITS = (*HIDDEN, OUTPUTS)
ACTIVATIONS = ("relu", "relu", "linear")
PARAMETERS = 12656  # 4*16+16 + 16*48+48 + 48*240+240
ADAM_DEFAULTS = {"beta_1": 0.9, "beta_2": 0.999, "epsilon": 1e-7}


def layer_seeds(seed: int) -> tuple[int, int, int]:
    """Three independent initialiser seeds (each in [0, 2^31)) derived from ``seed``."""
    words = np.random.SeedSequence(int(seed)).generate_state(len(UNITS))
    return tuple(int(w) & 0x7FFFFFFF for w in words)


def table4_model(seed: int) -> keras.Sequential:
    """A fresh Table-4 MLP whose ``he_uniform`` kernels are seeded from ``seed`` (biases 0)."""
    layers: list = [keras.Input(shape=(INPUTS,), name="SG")]
    for i, (units, activation, s) in enumerate(
        zip(UNITS, ACTIVATIONS, layer_seeds(seed), strict=True)
    ):
        layers.append(
            keras.layers.Dense(
                units,
                activation=activation,
                kernel_initializer=keras.initializers.HeUniform(seed=s),
                bias_initializer="zeros",
                name=f"dense{i + 1}",
            )
        )
    model = keras.Sequential(layers, name="table4")
    if model.count_params() != PARAMETERS:  # pragma: no cover - guards the constants above
        raise AssertionError(f"Table 4 model has {model.count_params()} parameters")
    return model


def adam(learning_rate: float = 0.001, name: str | None = None) -> keras.optimizers.Adam:
    """Adam with Keras' defaults (the paper's), at ``learning_rate``.

    ``name`` None takes Keras' next auto-numbered name ("adam_3"); a given name leaves that
    count alone, so the optimizers made later in the process are named as without it.
    """
    return keras.optimizers.Adam(learning_rate=learning_rate, name=name, **ADAM_DEFAULTS)


def compile_table4(
    model: keras.Model,
    learning_rate: float = 0.001,
    *,
    jit_compile: bool | str = "auto",
    steps_per_execution: int = 1,
    optimizer_name: str | None = None,
) -> keras.Model:
    """Compile ``model`` with Adam (Keras defaults) and the mean squared error; returns it.

    ``optimizer_name`` as for :func:`adam`.
    """
    model.compile(
        optimizer=adam(learning_rate, optimizer_name),
        loss=keras.losses.MeanSquaredError(),
        jit_compile=jit_compile,
        steps_per_execution=steps_per_execution,
    )
    return model


__all__ = [
    "ACTIVATIONS",
    "ADAM_DEFAULTS",
    "HIDDEN",
    "INPUTS",
    "OUTPUTS",
    "PARAMETERS",
    "UNITS",
    "adam",
    "compile_table4",
    "layer_seeds",
    "table4_model",
]
