"""What a member-step costs in its parts: Keras' Adam update alone against the trainer's step.

The trainer's member-step (``benchmarks/train_step.py``) is a forward pass, a backward pass
and Keras' Adam update of the member's 12,656 parameters, and the stacked trainer must give
``fit``'s bits (``paperrepro.learning.stacked.EpochScan``: an epoch in one call of
``paperrepro.learning.fused_adam``'s compiled kernel where it can be built, else one
compiled ``lax.scan`` of Keras' ``stateless_call`` and ``stateless_apply``). This benchmark
times, in one run, at the trainer's group size (K = 4) on one thread, 1881 steps an epoch:

- ``trainer``: the trainer's epoch as the workflow runs it;
- ``trainer_keras_update``: the same in the ``lax.scan`` of Keras' step (the same bits);
- ``trainer_sgd``: the same epoch with Keras' SGD (``w -= lr * g``): forward and backward
  with the cheapest update;
- ``adam_alone``: Keras' Adam ``stateless_apply`` alone on the same K = 4 weights, in the
  same kind of scan, each step's gradient ``c_t * w`` (one multiply, no network);
- ``sgd_alone``: Keras' SGD the same way;
- ``adam_no_sqrt_div``: Adam's formula written out with its square root and its division
  replaced by multiplications (not Adam: how much of ``adam_alone`` the two take);
- ``adam_by_hand``: Adam's formula written out as Keras computes it (a check that the
  written-out form costs what Keras' does, so the line above compares like with like);
- ``sqrt_div_alone``: only what Adam cannot be computed without, one correctly rounded
  square root and one division per parameter (``w - g / (sqrt(|w|) + epsilon)``, one pass).
  On CPUs whose divider does both (AMD Zen 3: about 5.1 and 3.7 cycles per 8 floats) this is
  the floor of any update that gives Keras' bits, however fused.

The floor of a member-step with Keras' Adam run by XLA is then about
``trainer_sgd - sgd_alone + adam_alone`` (forward and backward, plus the update at its cost
alone), and ``ratio`` is the trainer's member-step over that floor: below 1 where the fused
kernel runs. ``sqrt_div_alone`` is the floor of any member-step that gives Keras' bits, and
``over_divider`` the trainer's member-step over it. Times are medians of ``--epochs``
epochs after one that compiles, in microseconds per member-step; the parts take their
epochs in turn, round by round, so that the machine's drift falls on all alike.

Last stdout line: JSON with those figures (``us_*``), ``floor_us``, ``ratio`` and
``over_divider``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from train_step import STEPS, random_rows, synthetic

from paperrepro.experiments.cycles import PAPER_CYCLES
from paperrepro.learning.backend import configure, without_tensorflow

MEMBERS = 4  # the trainer's group size (trainer.DEFAULT_MAX_MEMBERS)


def trainer_epoch(optimizer: str, steps: int, epochs: int, fused: bool | None = None):
    """One epoch of the trainer (``EpochScan.fit``) with Keras' Adam or SGD, per call; Adam's
    update as the trainer runs it (``fused=None``), in the fused kernel or in Keras'
    ``stateless_apply``."""
    import jax.numpy as jnp
    import keras

    from paperrepro.learning import stacked as st

    X, Y = synthetic(PAPER_CYCLES)
    rows = random_rows(len(X), MEMBERS, steps, epochs, seed=0).reshape(epochs, steps, MEMBERS)
    model = st.initial_stacked(range(MEMBERS))
    if optimizer == "adam":
        st.compile_stacked(model, 0.001, steps)
    else:
        model.compile(
            optimizer=keras.optimizers.SGD(learning_rate=0.001),
            loss=st.member_mse_sum,
            jit_compile=True,
            steps_per_execution=steps,
        )
        model.optimizer.build(model.trainable_variables)
    scan = st.EpochScan(model, fused=fused)
    if not scan.fused:  # the scan's cycles on the device once; the kernel's stay in numpy
        X, Y = jnp.asarray(X), jnp.asarray(Y)
    done = [0]

    def run():
        scan.fit(X, Y, rows[done[0] % epochs], steps)
        done[0] += 1

    return run


def update_scan(update, gradient=lambda c, w: c * w):
    """A jitted epoch of ``update(weights, state, grads)`` alone: ``(weights, state, cs)``
    -> ``(weights, state)``, step t's gradients ``gradient(cs[t], w)`` of each weight."""
    import jax

    def body(carry, c):
        w, s = carry
        return update(w, s, [gradient(c, x) for x in w]), None

    return jax.jit(lambda w, s, cs: jax.lax.scan(body, (w, s), cs)[0], donate_argnums=(0, 1))


def update_epoch(update, steps: int):
    """:func:`update_scan` of ``steps`` steps on fresh K = 4 weights, one epoch per call."""
    import jax
    import jax.numpy as jnp

    from paperrepro.learning import stacked as st

    carry = list(update.init(st.initial_stacked(range(MEMBERS))))
    scale = jnp.asarray(np.random.default_rng(1).normal(0, 1e-2, steps).astype("float32"))
    epoch = update_scan(update)

    def run():
        carry[:] = epoch(carry[0], carry[1], scale)
        jax.block_until_ready(carry)

    return run


class KerasUpdate:
    """Keras' optimizer ``stateless_apply`` as the trainer calls it."""

    def __init__(self, optimizer):
        self.optimizer = optimizer

    def init(self, model):
        import jax.numpy as jnp

        self.optimizer.build(model.trainable_variables)
        weights = [jnp.array(v.value) for v in model.trainable_variables]
        return weights, [jnp.array(v.value) for v in self.optimizer.variables]

    def __call__(self, weights, state, grads):
        weights, state = self.optimizer.stateless_apply(state, grads, weights)
        return weights, state


class SqrtDiv:
    """A square root and a division per weight, in one pass: ``w - g / (sqrt(|w|) + eps)``."""

    def init(self, model):
        import jax.numpy as jnp

        return [jnp.array(v.value) for v in model.trainable_variables], ()

    def __call__(self, weights, state, grads):
        import jax.numpy as jnp

        return [
            w - g / (jnp.sqrt(jnp.abs(w)) + 1e-7) for w, g in zip(weights, grads, strict=True)
        ], state


class HandAdam:
    """Adam as Keras 3 computes it (``keras.optimizers.Adam.update_step``), written out.

    With ``exact=False`` the square root and the division become multiplications.
    """

    def __init__(self, exact: bool, lr=0.001, beta_1=0.9, beta_2=0.999, epsilon=1e-7):
        self.exact = exact
        self.lr, self.beta_1, self.beta_2, self.epsilon = lr, beta_1, beta_2, epsilon

    def init(self, model):
        import jax.numpy as jnp

        weights = [jnp.array(v.value) for v in model.trainable_variables]
        zeros = [jnp.zeros_like(w) for w in weights]
        return weights, (jnp.zeros((), "int32"), zeros, [z + 0 for z in zeros])

    def __call__(self, weights, state, grads):
        import jax.numpy as jnp

        step, ms, vs = state
        t = (step + 1).astype("float32")
        alpha = self.lr * jnp.sqrt(1 - self.beta_2**t) / (1 - self.beta_1**t)
        out_w, out_m, out_v = [], [], []
        for w, m, v, g in zip(weights, ms, vs, grads, strict=True):
            m = m + (g - m) * (1 - self.beta_1)
            v = v + (jnp.square(g) - v) * (1 - self.beta_2)
            if self.exact:
                w = w - (m * alpha) / (jnp.sqrt(v) + self.epsilon)
            else:
                w = w - (m * alpha) * (v + self.epsilon)
            out_w.append(w)
            out_m.append(m)
            out_v.append(v)
        return out_w, (step + 1, out_m, out_v)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS, help="steps per epoch")
    parser.add_argument("--epochs", type=int, default=5, help="timed epochs per part")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    if args.steps < 1 or args.epochs < 1:
        raise SystemExit(f"--steps={args.steps} --epochs={args.epochs}: expected both >= 1")
    configure("jax", args.threads)
    without_tensorflow()
    import keras

    from paperrepro.learning.model import ADAM_DEFAULTS

    steps, epochs = args.steps, args.epochs
    from paperrepro.learning import fused_adam

    print(fused_adam.describe())
    runs = {
        "trainer": trainer_epoch("adam", steps, epochs),
        "trainer_keras_update": trainer_epoch("adam", steps, epochs, fused=False),
        "trainer_sgd": trainer_epoch("sgd", steps, epochs),
        "adam_alone": update_epoch(
            KerasUpdate(keras.optimizers.Adam(learning_rate=0.001, **ADAM_DEFAULTS)), steps
        ),
        "sgd_alone": update_epoch(KerasUpdate(keras.optimizers.SGD(learning_rate=0.001)), steps),
        "adam_no_sqrt_div": update_epoch(HandAdam(exact=False), steps),
        "adam_by_hand": update_epoch(HandAdam(exact=True), steps),
        "sqrt_div_alone": update_epoch(SqrtDiv(), steps),
    }
    for run in runs.values():
        run()  # compiles
    # Round by round, one epoch of each part in turn: the machine's drift (a shared host
    # moves these figures by 5-10% from minute to minute) falls on every part alike.
    seconds = {name: [] for name in runs}
    for _ in range(epochs):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            seconds[name].append(time.perf_counter() - start)
    us = {name: statistics.median(t) / (steps * MEMBERS) * 1e6 for name, t in seconds.items()}
    for name, value in us.items():
        print(f"{name:17s} {value:6.2f} us/member-step (K={MEMBERS}, median of {epochs})")
    floor = us["trainer_sgd"] - us["sgd_alone"] + us["adam_alone"]
    ratio = us["trainer"] / floor
    print(
        f"floor with Keras' Adam run by XLA: {floor:.2f} us/member-step (forward and backward "
        f"{us['trainer_sgd'] - us['sgd_alone']:.2f} + Adam alone {us['adam_alone']:.2f}); "
        f"the trainer is {ratio:.2f}x it (with Keras' stateless_apply "
        f"{us['trainer_keras_update'] / floor:.2f}x); square root and division "
        f"{us['adam_by_hand'] - us['adam_no_sqrt_div']:.2f} us of Adam"
    )
    over_divider = us["trainer"] / us["sqrt_div_alone"]
    print(
        f"floor of any step with Keras' bits: {us['sqrt_div_alone']:.2f} us/member-step (a "
        f"square root and a division per parameter); the trainer is {over_divider:.2f}x it"
    )
    result = {
        "benchmark": "adam_floor",
        "members": MEMBERS,
        "steps": steps,
        "threads": args.threads,
        **{f"us_{name}": round(value, 3) for name, value in us.items()},
        "floor_us": round(floor, 3),
        "over_divider": round(over_divider, 3),
        "ratio": round(ratio, 3),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
