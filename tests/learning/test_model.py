"""Table 4 as built: layers, activations, initialisers, parameters, optimiser; the backend setup."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from paperrepro.learning.backend import BackendError, configure

configure("jax", 1)  # before keras is imported anywhere in this process

import keras  # noqa: E402
import numpy as np  # noqa: E402

from paperrepro.learning import stacked as st  # noqa: E402
from paperrepro.learning.model import PARAMETERS, compile_table4, table4_model  # noqa: E402


def test_table4_architecture_and_parameter_count() -> None:
    model = table4_model(seed=3)
    assert PARAMETERS == 12656
    assert model.count_params() == 12656
    assert model.input_shape == (None, 4)
    assert model.output_shape == (None, 240)
    dense = model.layers
    assert [type(layer) for layer in dense] == [keras.layers.Dense] * 3
    assert [layer.units for layer in dense] == [16, 48, 240]
    assert [layer.activation.__name__ for layer in dense] == ["relu", "relu", "linear"]
    assert [layer.count_params() for layer in dense] == [4 * 16 + 16, 16 * 48 + 48, 48 * 240 + 240]
    for layer, fan_in in zip(dense, (4, 16, 48), strict=True):
        assert isinstance(layer.kernel_initializer, keras.initializers.HeUniform)
        assert isinstance(layer.bias_initializer, keras.initializers.Zeros)
        kernel, bias = layer.get_weights()
        assert np.all(bias == 0.0)
        limit = np.sqrt(6.0 / fan_in)  # he_uniform: U(-sqrt(6 / fan_in), +sqrt(6 / fan_in))
        assert np.all(np.abs(kernel) <= limit)
        assert np.abs(kernel).max() > 0.8 * limit  # spread over the range, not a narrow init


def test_initialisation_is_seeded() -> None:
    a, b, c = (table4_model(s).get_weights() for s in (7, 7, 8))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not any(np.array_equal(x, y) for x, y in zip(a[::2], c[::2], strict=True))
    kernels = a[::2]  # the three layers draw from different seeds
    assert not np.array_equal(kernels[1][:4, :16].ravel(), kernels[0].ravel())


def test_compile_uses_keras_adam_defaults_and_mse() -> None:
    model = compile_table4(table4_model(0))
    opt = model.optimizer
    assert isinstance(opt, keras.optimizers.Adam)
    assert float(opt.learning_rate.numpy()) == pytest.approx(0.001)
    assert (opt.beta_1, opt.beta_2, opt.epsilon) == (0.9, 0.999, 1e-7)
    assert not opt.amsgrad and not opt.use_ema
    assert opt.weight_decay is None
    assert opt.clipnorm is None and opt.clipvalue is None and opt.global_clipnorm is None
    assert isinstance(model.loss, keras.losses.MeanSquaredError)


def test_stacked_forward_is_each_member_forward() -> None:
    members = [table4_model(s) for s in (1, 2, 3)]
    stacked = st.from_members(members)
    assert stacked.count_params() == 3 * PARAMETERS
    x = np.random.default_rng(0).uniform(-1, 1, (5, 3, 4)).astype("float32")
    out = st.predict_members(stacked, x)
    for k, member in enumerate(members):
        np.testing.assert_allclose(out[:, k], member.predict(x[:, k], verbose=0), atol=1e-6)
    for k in range(3):
        got = st.member_weights(stacked, k)
        assert all(np.array_equal(g, w) for g, w in zip(got, members[k].get_weights(), strict=True))


def test_member_mse_sum_keeps_each_member_gradient() -> None:
    rng = np.random.default_rng(1)
    y_true = rng.normal(size=(1, 3, 240)).astype("float32")
    y_pred = rng.normal(size=(1, 3, 240)).astype("float32")
    loss = keras.ops.convert_to_numpy(st.member_mse_sum(y_true, y_pred))
    each = keras.ops.convert_to_numpy(keras.losses.mean_squared_error(y_true[0], y_pred[0]))
    np.testing.assert_allclose(loss, [each.sum()], rtol=1e-6)


def test_configure_refuses_another_backend_once_keras_is_imported() -> None:
    with pytest.raises(BackendError) as info:
        configure("tensorflow", 1)
    message = str(info.value)
    assert "\n" not in message and "'jax'" in message and "'tensorflow'" in message
    configure("jax", 1)  # the same backend again is fine


@pytest.mark.parametrize(("backend", "threads"), [("unknown", 1), ("jax", 0), ("jax", 1.5)])
def test_configure_rejects_bad_arguments(backend, threads) -> None:
    with pytest.raises(BackendError) as info:
        configure(backend, threads)
    assert "\n" not in str(info.value)


def test_configure_sets_backend_and_thread_pools() -> None:
    code = (
        "import json, os\n"
        "from paperrepro.learning.backend import configure\n"
        "configure('tensorflow', 3)\n"
        "keys = ['KERAS_BACKEND', 'TF_NUM_INTRAOP_THREADS', 'TF_NUM_INTEROP_THREADS',\n"
        "        'OMP_NUM_THREADS', 'NPROC', 'XLA_FLAGS', 'TF_CPP_MIN_LOG_LEVEL']\n"
        "first = {k: os.environ.get(k) for k in keys}\n"
        "configure('jax', 1)\n"
        "print(json.dumps([first, {k: os.environ.get(k) for k in keys}]))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "TF_CPP_MIN_LOG_LEVEL")}
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert run.returncode == 0, run.stderr
    tf_env, jax_env = json.loads(run.stdout.strip().splitlines()[-1])
    assert tf_env["KERAS_BACKEND"] == "tensorflow"
    assert tf_env["TF_NUM_INTRAOP_THREADS"] == tf_env["TF_NUM_INTEROP_THREADS"] == "3"
    assert tf_env["OMP_NUM_THREADS"] == tf_env["NPROC"] == "3"
    assert tf_env["XLA_FLAGS"] is None and tf_env["TF_CPP_MIN_LOG_LEVEL"] == "2"
    assert jax_env["KERAS_BACKEND"] == "jax" and jax_env["NPROC"] == "1"
    assert jax_env["XLA_FLAGS"] == (
        "--xla_cpu_copy_insertion_use_region_analysis=true --xla_cpu_multi_thread_eigen=false"
    )


def test_adam_state_round_trips_through_the_public_optimizer_api() -> None:
    rng = np.random.default_rng(2)
    xs = rng.uniform(-1, 1, (3, 2, 4)).astype("float32")
    ys = rng.normal(size=(3, 2, 240)).astype("float32")
    model = st.compile_stacked(st.initial_stacked([4, 5]), 0.001, 3)
    st.fit_epochs(model, xs, ys, 3)
    iterations, momentum, velocity = st.adam_state(model)
    assert iterations == 3
    weights = model.trainable_variables
    for name, w in zip(st.WEIGHT_NAMES, weights, strict=True):
        assert momentum[name].shape == velocity[name].shape == tuple(w.shape)
        # first moments of either sign, second moments (squares) never negative
        assert np.any(momentum[name] < 0) and np.all(velocity[name] >= 0)
        assert np.any(velocity[name] > 0)
    other = st.compile_stacked(st.stacked_model(2), 0.001, 3)
    st.set_adam_state(other, iterations, momentum, velocity)
    for got, want in zip(other.optimizer.variables, model.optimizer.variables, strict=True):
        assert np.array_equal(got.numpy(), want.numpy()), got.path
    member = st.extract_member(model, 1)
    k_iterations, k_momentum, k_velocity = st.adam_state(member)
    assert k_iterations == 3
    for name in st.WEIGHT_NAMES:
        assert np.array_equal(k_momentum[name], momentum[name][1])
        assert np.array_equal(k_velocity[name], velocity[name][1])
    with pytest.raises(ValueError, match=r"of shape \(3, 240\): expected \(2, 240\)"):
        st.set_adam_state(other, 0, momentum, {**velocity, "b3": np.zeros((3, 240))})


def test_a_jax_process_saves_and_loads_models_without_tensorflow(tmp_path) -> None:
    # What the workflow's JAX training jobs do (backend.without_tensorflow and
    # without_matplotlib): Keras then saves with plain file IO, the same weights, and a
    # fresh process loads them; neither package is imported.
    code = f"""
import sys
from paperrepro.learning.backend import configure, without_matplotlib, without_tensorflow
configure("jax", 1)
without_tensorflow()
without_matplotlib()
import keras, numpy as np
from paperrepro.learning.model import compile_table4, table4_model
model = table4_model(7)
compile_table4(model, 0.001)
keras.saving.save_model(model, {str(tmp_path / "m.keras")!r})
again = keras.saving.load_model({str(tmp_path / "m.keras")!r})
same = all(np.array_equal(a, b) for a, b in zip(model.get_weights(), again.get_weights()))
try:
    import tensorflow
    refused = False
except ImportError:
    refused = True
try:
    import matplotlib.pyplot
    refused = False
except ImportError:
    pass
print(same, refused, sys.modules.get("tensorflow") is None, "matplotlib" not in sys.modules)
"""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.split() == ["True", "True", "True", "True"], run.stdout


def test_refusing_a_package_already_imported_is_an_error() -> None:
    code = """
import matplotlib
from paperrepro.learning.backend import without_matplotlib
without_matplotlib()
"""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    assert "matplotlib is already imported: call backend.without_matplotlib() first" in run.stderr
