"""Keras' training of a stacked MLP, a whole epoch as one compiled C++ call.

A member-step of the trainer (``stacked.EpochScan``) is a forward pass, a backward pass and
Keras' Adam update of 12,656 parameters. XLA runs it as some thirty small programs per step
(each dot, each fused loop; the update of each kernel in three loops, each recomputing the
kernel's gradient, an outer product at batch size 1). ``mlp_epoch.cc`` runs a whole epoch of
every member in one call: per step the forward pass, the loss, the backward pass and the
update of every kernel and bias (each kernel in one pass from its gradient's two factors, the
layer's input and its bias gradient), each with the arithmetic XLA emits for Keras' step (the
same order of sums, the same roundings, the same fused multiply-adds, XLA's floating-point
mode), so the weights, moments and losses equal Keras' bit for bit
(``tests/learning/test_fused_adam.py``). What is left is bound by the CPU's divider (a
correctly rounded square root and division per parameter: ``benchmarks/adam_floor.py``,
``sqrt_div_alone``) and about as much by moving the output layer's weights and moments
between the caches every step. It is called through ``ctypes`` on numpy arrays, updated in place: no
XLA program to trace or compile per job, no copy of the state per epoch.

The kernel is compiled on first use by the system's C++ compiler (``$CXX``, else ``c++``)
into ``$XDG_CACHE_HOME/paperrepro`` (``~/.cache/paperrepro``), named by a hash of its
source, flags and compiler, and written under a temporary name then renamed, so that jobs
starting together do not read a half-written library. Where the CPU has AVX-512F and
AVX-512DQ it is built with them (:func:`isa`; ``PAPERREPRO_KERNEL_ISA=avx2`` for the AVX2
build anyway): the same bits as the AVX2 build, and on a CPU whose divider takes sixteen
floats at once about 0.64 of its time. Where it cannot be had (no compiler,
a compiler error, a CPU without AVX2 and FMA, not x86-64, or ``PAPERREPRO_FUSED_ADAM=0``),
:func:`status` says why and the trainer runs Keras' own ``stateless_apply`` instead: the
same bits, slower.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from paperrepro.kernels import REQUIRED_FLAGS, cpu_flags

SOURCE = Path(__file__).with_name("mlp_epoch.cc")
SYMBOL = "paperrepro_mlp_epoch"  # the C function the library exports
PER_LAYER = 6  # arrays per layer: w, m, v, b, mb, vb
# AVX2 and FMA intrinsics; no contraction but the FMAs the source writes, no errno for sqrt.
FLAGS = ("-O3", "-mavx2", "-mfma", "-ffp-contract=off", "-fno-math-errno", "-std=c++17")
# Each instruction set's flags on top of FLAGS, and the CPU flags it needs. With AVX-512 the
# output layer's update and the forward passes run sixteen floats at a time: the same
# operations, the same bits.
ISA_FLAGS = {"avx2": (), "avx512": ("-mavx512f", "-mavx512dq")}
ISA_CPU = {"avx2": REQUIRED_FLAGS, "avx512": REQUIRED_FLAGS | {"avx512f", "avx512dq"}}
SWITCH = "PAPERREPRO_FUSED_ADAM"  # "0": the scan of Keras' step, not the fused kernel
ISA_SWITCH = "PAPERREPRO_KERNEL_ISA"  # "avx2" or "avx512"; unset: the widest the CPU runs
BUILD_SECONDS = 300
LINE = 64  # bytes in a cache line: where host_copy starts its arrays

_state: dict[str, object] = {}  # "reason": why not (None: loaded); "epoch": the function


class FusedAdamUnavailable(RuntimeError):
    """The fused kernel cannot be built or loaded here (the message says why)."""


def cache_dir() -> Path:
    """Where the compiled kernel is kept: ``$XDG_CACHE_HOME/paperrepro`` or
    ``~/.cache/paperrepro``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "paperrepro"


def _compiler() -> str:
    name = os.environ.get("CXX", "c++")
    path = shutil.which(name)
    if path is None:
        raise FusedAdamUnavailable(f"no C++ compiler: {name!r} not found (set CXX)")
    return path


def _compiler_version(compiler: str) -> str:
    try:
        out = subprocess.run(
            [compiler, "--version"], capture_output=True, text=True, timeout=30, check=True
        )
    except (OSError, subprocess.SubprocessError) as exc:
        raise FusedAdamUnavailable(f"C++ compiler {compiler} does not run: {exc}") from None
    return out.stdout.splitlines()[0] if out.stdout else ""


def isa(flags: frozenset[str] | None = None) -> str:
    """The instruction set the kernel is built for: ``$PAPERREPRO_KERNEL_ISA`` if set (``avx2``
    or ``avx512``), else ``avx512`` where the CPU (``flags``, default this one's) has AVX-512F
    and AVX-512DQ, else ``avx2``."""
    chosen = os.environ.get(ISA_SWITCH, "")
    if chosen:
        if chosen not in ISA_FLAGS:
            raise ValueError(
                f"{ISA_SWITCH}={chosen!r}: expected one of {', '.join(ISA_FLAGS)} (or unset)"
            )
        return chosen
    return "avx512" if ISA_CPU["avx512"] <= (cpu_flags() if flags is None else flags) else "avx2"


def build(
    directory: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] = SOURCE,
    instruction_set: str | None = None,
) -> Path:
    """The compiled kernel (built if missing) in ``directory`` (default :func:`cache_dir`);
    ``source`` another version of ``mlp_epoch.cc`` (``benchmarks/kernel_ab.py``);
    ``instruction_set`` one of :data:`ISA_FLAGS` (default :func:`isa`)."""
    source = Path(source)
    chosen = instruction_set or isa()
    if chosen not in ISA_FLAGS:
        raise ValueError(f"instruction set {chosen!r}: expected one of {', '.join(ISA_FLAGS)}")
    flags = (*FLAGS, *ISA_FLAGS[chosen])
    compiler = _compiler()
    digest = hashlib.sha256()
    for part in (
        source.read_bytes(),
        " ".join(flags).encode(),
        _compiler_version(compiler).encode(),
    ):
        digest.update(part)
        digest.update(b"\0")
    out_dir = Path(directory) if directory is not None else cache_dir()
    library = out_dir / f"{SOURCE.stem}-{digest.hexdigest()[:16]}.so"  # named by the source
    if library.exists():
        return library
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{library.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as exc:
        raise FusedAdamUnavailable(f"cannot write the kernel to {out_dir}: {exc}") from None
    command = [compiler, *flags, "-shared", "-fPIC", "-w"]
    try:
        done = subprocess.run(
            [*command, str(source), "-o", tmp],
            capture_output=True,
            text=True,
            timeout=BUILD_SECONDS,
        )
        if done.returncode != 0:
            # The compiler's own diagnostics ("file:line:col: error: ..."), not lines that
            # merely mention a type named Error.
            lines = [line for line in done.stderr.splitlines() if "error:" in line.lower()]
            first = (lines or done.stderr.splitlines() or ["no message"])[0]
            raise FusedAdamUnavailable(f"{Path(compiler).name} failed on {source.name}: {first}")
        os.replace(tmp, library)
    except subprocess.TimeoutExpired:
        raise FusedAdamUnavailable(f"compiling {source.name} took over {BUILD_SECONDS} s") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return library


def _why_not() -> str | None:
    if os.environ.get(SWITCH, "1") == "0":
        return f"{SWITCH}=0"
    if platform.machine().lower() not in {"x86_64", "amd64"}:
        return f"the kernel is x86-64 code, this machine is {platform.machine()}"
    missing = sorted(ISA_CPU[isa()] - cpu_flags())
    if missing:
        return f"the CPU lacks {', '.join(missing)}"
    return None


def load(library: str | os.PathLike[str]):
    """The epoch function of a compiled kernel (:func:`build`), through ``ctypes``."""
    epoch = getattr(ctypes.CDLL(str(library)), SYMBOL)
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    # consts, window, pad, alpha, steps, K, rows, X, Y, n_rows, n_layers, dims,
    # state, losses, error, error_size
    epoch.argtypes = [ptr, i64, i64, ptr, i64, i64, ptr, ptr, ptr, i64, i64, ptr]
    epoch.argtypes += [ptr, ptr, ctypes.c_char_p, i64]
    epoch.restype = ctypes.c_int
    return epoch


@contextlib.contextmanager
def kernel_from(source: str | os.PathLike[str] = SOURCE, instruction_set: str | None = None):
    """Within the block, the trainer's epochs run the kernel built from ``source`` (another
    version of ``mlp_epoch.cc``) for ``instruction_set`` (default :func:`isa`), to time or
    compare two builds in one process (``benchmarks/kernel_ab.py``); the loaded kernel is back
    after it."""
    reason = status()
    if reason is not None:
        raise FusedAdamUnavailable(f"fused Adam not loaded: {reason}")
    saved = _state["epoch"]
    _state["epoch"] = load(build(source=source, instruction_set=instruction_set))
    try:
        yield
    finally:
        _state["epoch"] = saved


def status() -> str | None:
    """None when the kernel is loaded (built first if need be); else why not, in one line.
    Decided once per process."""
    if "reason" not in _state:
        reason = _why_not()
        if reason is None:
            try:
                _state["epoch"] = load(build())
            except (FusedAdamUnavailable, OSError, AttributeError) as exc:
                reason = str(exc)
        _state["reason"] = reason
    return _state["reason"]  # type: ignore[return-value]


def available() -> bool:
    """Whether the fused kernel is registered (:func:`status`)."""
    return status() is None


def describe() -> str:
    """One line for a job's log: which training step the trainer runs."""
    reason = status()
    if reason is None:
        return f"Training step: fused kernel ({SOURCE.name}, {isa()}), a whole epoch per call"
    return (
        "Training step: Keras' stateless_call and stateless_apply "
        f"(fused kernel unavailable: {reason})"
    )


def host_copy(x) -> np.ndarray:
    """A writable C-contiguous copy of ``x`` (its dtype) whose data starts on a cache line.

    numpy starts its arrays at any multiple of 16 bytes, so half of the kernel's 32-byte loads
    and stores of such an array span two cache lines; from line-aligned arrays the trainer's
    epoch is about 2% faster, with the same bits (docs/training-speed.md)."""
    a = np.asarray(x)
    raw = np.empty(a.nbytes + LINE, dtype=np.uint8)
    start = -raw.ctypes.data % LINE
    out = raw[start : start + a.nbytes].view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


def _array(name: str, x, dtype: str, shape: tuple[int, ...], writable: bool = False):
    if not (
        isinstance(x, np.ndarray)
        and x.dtype == dtype
        and x.shape == shape
        and x.flags.c_contiguous
        and (x.flags.writeable or not writable)
    ):
        got = f"{type(x).__name__} {getattr(x, 'dtype', '?')} {getattr(x, 'shape', '?')}"
        raise ValueError(
            f"mlp_epoch: expected {name} a C-contiguous {'writable ' * writable}numpy {dtype} "
            f"array of shape {shape}, got {got}"
        )
    return x.ctypes.data


def mlp_epoch(consts, reduction, alpha, X, Y, rows, layers) -> np.ndarray:
    """One epoch of a stacked MLP (ReLU hidden layers, a linear output, ``member_mse_sum``),
    on numpy arrays, in place: for each of ``rows`` (steps, K) int32 (member k's sample of
    step t: ``X[rows[t, k]]``, ``Y[rows[t, k]]``, float32) the forward pass, the loss, the
    backward pass and Adam's update, with XLA's arithmetic for Keras' step. ``layers``: each
    layer's ``(w, m, v, b, mb, vb)`` float32, w, m, v (K, n_in, n_out) and b, mb, vb (K,
    n_out), updated in place; ``alpha`` (steps,) float32 Adam's step size of each step;
    ``consts`` = (1 - beta_1, 1 - beta_2, epsilon, c, 1/n_out) float32, c the output
    gradient's scale; ``reduction`` = (window, pad) of the loss's sum. Returns each member's
    summed loss (K,) float32. :func:`status` first."""
    reason = status()
    if reason is not None:
        raise FusedAdamUnavailable(f"fused Adam not loaded: {reason}")
    if not layers or any(len(layer) != PER_LAYER for layer in layers):
        raise ValueError(f"mlp_epoch: expected {PER_LAYER} arrays per layer (w, m, v, b, mb, vb)")
    rows_shape = getattr(rows, "shape", ())
    if len(rows_shape) != 2:
        raise ValueError(f"mlp_epoch: expected rows of shape (steps, K), got {rows_shape}")
    steps, K = rows_shape
    w_shape = getattr(layers[0][0], "shape", ())
    n_rows = getattr(X, "shape", (0,))[0]
    dims, state = [], []
    for i, layer in enumerate(layers):
        shape = getattr(layer[0], "shape", ())
        if len(shape) != 3 or shape[0] != K:
            raise ValueError(f"mlp_epoch: expected layer {i}'s w of shape (K={K}, n_in, n_out)")
        _, n_in, n_out = shape
        dims += [n_in, n_out]
        for j, (name, x) in enumerate(zip(("w", "m", "v", "b", "mb", "vb"), layer, strict=True)):
            want = (K, n_in, n_out) if j < 3 else (K, n_out)
            state.append(_array(f"layer {i}'s {name}", x, "float32", want, writable=True))
    consts_p = _array("consts", consts, "float32", (5,))
    alpha_p = _array("alpha", alpha, "float32", (steps,))
    rows_p = _array("rows", rows, "int32", (steps, K))
    X_p = _array("X", X, "float32", (n_rows, w_shape[1]))
    Y_p = _array("Y", Y, "float32", (n_rows, dims[-1]))
    window, pad = (int(r) for r in reduction)
    dims_array = np.asarray(dims, dtype=np.int64)  # referenced until the call returns
    losses = np.zeros(K, dtype="float32")
    error = ctypes.create_string_buffer(256)
    epoch = _state["epoch"]
    failed = epoch(
        consts_p, window, pad, alpha_p, steps, K, rows_p, X_p, Y_p, n_rows, len(layers),
        dims_array.ctypes.data, (ctypes.c_void_p * len(state))(*state),
        losses.ctypes.data, error, len(error),
    )  # fmt: skip
    if failed:
        raise ValueError(error.value.decode())
    return losses


__all__ = [
    "SOURCE",
    "SWITCH",
    "FusedAdamUnavailable",
    "available",
    "build",
    "cache_dir",
    "describe",
    "host_copy",
    "isa",
    "kernel_from",
    "load",
    "mlp_epoch",
    "status",
]
