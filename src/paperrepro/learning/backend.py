"""Pick the Keras backend and size its thread pools, before Keras is imported.

Keras 3 reads ``KERAS_BACKEND`` once, when ``keras`` is first imported, and the backends size
their thread pools once, when their runtime starts; so :func:`configure` must run before the
first ``import keras`` (or ``jax`` / ``tensorflow``) of the process. It sets, for ``threads``
= N:

- ``KERAS_BACKEND`` = ``jax`` or ``tensorflow``;
- JAX / XLA:CPU: ``NPROC=N``, which the installed XLA (jaxlib 0.10) reads for the size of its
  intra-op (``tf_XLAEigen``) thread pool, and, for N = 1, ``--xla_cpu_multi_thread_eigen=false``
  in ``XLA_FLAGS`` (Eigen kernels on the calling thread). XLA rejects unknown ``--`` flags and
  silently ignores bare words, so ``intra_op_parallelism_threads=N`` is not used: this XLA
  does not read it; and, for JAX only, ``--xla_cpu_copy_insertion_use_region_analysis=true``:
  without it XLA copies every weight at every step of the trainer's ``lax.scan`` (the old
  weights are still read when the new ones are written into the loop's buffers); the region
  analysis proves the copies unneeded. It changes no arithmetic (the trained weights are the
  same bit for bit) and saves about a tenth of a member-step (``benchmarks/train_step.py``).
  TensorFlow's XLA does not know the flag (an unknown flag is fatal), so it is not set there;
- TensorFlow: ``TF_NUM_INTRAOP_THREADS=N`` and ``TF_NUM_INTEROP_THREADS=N``, read when TF's
  runtime starts (the same as ``tf.config.threading.set_*_parallelism_threads`` before any op);
- ``OMP_NUM_THREADS=N`` for any OpenMP / oneDNN code underneath;
- ``TF_CPP_MIN_LOG_LEVEL=2`` (unless already set): no TF C++ info or warning lines.

Snakemake's ``threads:`` of a rule only reserves cores in its scheduler; it does not limit
the thread pools of TensorFlow or XLA, which by default start one thread per core of the
machine. A training rule therefore passes its ``{threads}`` to :func:`configure`, so that
two jobs on two cores do not each start pools for all cores.
"""

from __future__ import annotations

import os
import sys

BACKENDS = ("jax", "tensorflow")
_EIGEN_SINGLE = "--xla_cpu_multi_thread_eigen=false"
_REGION_ANALYSIS = "--xla_cpu_copy_insertion_use_region_analysis=true"
_MANAGED = (_EIGEN_SINGLE, _REGION_ANALYSIS)


class BackendError(RuntimeError):
    """The backend cannot be configured as asked (one-line message)."""


def configure(backend: str, threads: int) -> None:
    """Select the Keras ``backend`` and limit its thread pools to ``threads`` (>= 1).

    Call before the first ``import keras``. If Keras is already imported with the same
    backend this is a no-op (the thread pools of a started runtime cannot be resized); with
    a different backend it raises :class:`BackendError`.
    """
    if backend not in BACKENDS:
        raise BackendError(f"backend={backend!r}: expected one of {', '.join(BACKENDS)}")
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise BackendError(f"threads={threads!r}: expected an integer >= 1")
    if "keras" in sys.modules:
        current = current_backend()
        if current != backend:
            raise BackendError(
                f"keras is already imported with backend {current!r}: cannot switch to "
                f"{backend!r} in this process; call configure() before importing keras"
            )
        return
    n = str(threads)
    os.environ["KERAS_BACKEND"] = backend
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    os.environ["OMP_NUM_THREADS"] = n
    os.environ["TF_NUM_INTRAOP_THREADS"] = n
    os.environ["TF_NUM_INTEROP_THREADS"] = n
    os.environ["NPROC"] = n
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if f not in _MANAGED]
    if backend == "jax":
        flags.append(_REGION_ANALYSIS)
    if threads == 1:
        flags.append(_EIGEN_SINGLE)
    if flags:
        os.environ["XLA_FLAGS"] = " ".join(flags)
    else:
        os.environ.pop("XLA_FLAGS", None)


class _Refused:
    """A meta-path finder that refuses the packages ``names`` and their submodules."""

    def __init__(self, *names: str, why: str):
        self.names = names
        self.why = why

    def find_spec(self, name, path=None, target=None):
        if any(name == n or name.startswith(f"{n}.") for n in self.names):
            raise ImportError(f"{name}: kept out of this process ({self.why})")
        return None


def _refuse(*names: str, why: str) -> None:
    for name in names:
        if sys.modules.get(name) is not None:
            raise BackendError(f"{name} is already imported: call {why}() first")
    if not any(isinstance(f, _Refused) and f.names == names for f in sys.meta_path):
        sys.meta_path.insert(0, _Refused(*names, why=why))


def without_tensorflow() -> None:
    """Keep TensorFlow out of this process (a job on the JAX backend).

    Keras' saving and loading import TensorFlow only to probe for its file system layer
    (``tf.io.gfile``); without it they use plain file IO. The probe's import cost 2.2 s of
    CPU (7 s of wall time under load) per process here, the first time a job saved a model,
    and the saved files are the same but for the date and object ids Keras writes into every
    archive. After this call ``import tensorflow`` raises ImportError, which Keras' probe
    takes as "not installed". Raises :class:`BackendError` if TensorFlow is already imported.
    """
    _refuse("tensorflow", why="backend.without_tensorflow")


def without_matplotlib() -> None:
    """Keep Matplotlib out of this process (a training job, which draws nothing).

    ``import keras`` imports ``matplotlib.pyplot`` for its image-gallery utilities when it is
    installed (0.4-1.1 s of a training job's start here) and does without it otherwise:
    Keras tries the import and sets its plotting module to None on ImportError. Raises
    :class:`BackendError` if Matplotlib is already imported.
    """
    _refuse("matplotlib", why="backend.without_matplotlib")


def current_backend() -> str | None:
    """The backend of the imported Keras, or None if Keras is not imported yet."""
    if "keras" not in sys.modules:
        return None
    import keras

    return keras.backend.backend()


__all__ = [
    "BACKENDS",
    "BackendError",
    "configure",
    "current_backend",
    "without_matplotlib",
    "without_tensorflow",
]
