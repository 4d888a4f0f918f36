"""Inference time of the proposed method for one cycle, against ``model.predict`` per joint.

Twelve Table-4 models (seeded, untrained: the arithmetic is the same) are saved as
``.keras`` files and loaded by the PM's own loader, which stacks their weights for one
NumPy pass per cycle (:mod:`paperrepro.sim.policies`). The baseline calls each joint's
``model.predict`` on the same input, as a direct use of the Keras models would. Both must
agree. For comparison, the conventional method's planning time of a whole cycle is measured
on the paper's walk. Last stdout line: JSON with medians (ms per cycle) and the ratio.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from paperrepro.learning.backend import configure

configure("jax", 1)

import numpy as np  # noqa: E402

from paperrepro.apps.walk import WalkOptions, walk_once  # noqa: E402
from paperrepro.config import compose  # noqa: E402
from paperrepro.learning.joint_models import joint_dir, load_joint_models  # noqa: E402
from paperrepro.learning.model import table4_model  # noqa: E402
from paperrepro.robot.model import N_JOINTS  # noqa: E402

REPEATS = 200
BASELINE_REPEATS = 10
EPOCHS = 1  # the directory name the loader expects


def time_call(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> int:
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory(prefix="paperrepro-bench-policy-") as tmp:
        models = [table4_model(seed) for seed in range(N_JOINTS)]
        for j, model in enumerate(models):
            path = joint_dir(tmp, j, EPOCHS) / "fold0.keras"
            path.parent.mkdir(parents=True)
            model.save(path)
        pm = load_joint_models(tmp, EPOCHS, [0] * N_JOINTS)
    x = np.array([[0.0, 0.0, 0.0, -0.25]])
    xs = rng.uniform(-1, 1, size=(REPEATS, 4))

    predicted = np.stack([m.predict(x, verbose=0)[0] for m in models], axis=1)
    agreement = float(np.abs(pm.predict(x)[0] - predicted).max())
    if agreement > 1e-4:
        print(f"policy benchmark: PM and predict differ by {agreement} rad", file=sys.stderr)
        return 1

    it = iter(xs)
    pm_s = time_call(lambda: pm.cycle(*np.split(next(it), 2)), REPEATS)
    for m in models:  # warm each predict once (tracing) before timing
        m.predict(x, verbose=0)
    base_s = time_call(lambda: [m.predict(x, verbose=0) for m in models], BASELINE_REPEATS)

    cfg = compose()
    with tempfile.TemporaryDirectory(prefix="paperrepro-bench-policy-") as tmp:
        walk = walk_once(WalkOptions("cm", (0.0, 0.0), (0.0, -0.25), False), cfg, Path(tmp))
    cm_ms = [1e3 * c.command.compute_s for c in walk.cycles]

    pm_ms = 1e3 * statistics.median(pm_s)
    base_ms = 1e3 * statistics.median(base_s)
    print(f"PM inference per cycle:     median {pm_ms:.4f} ms over {REPEATS}")
    print(f"predict per joint x 12:     median {base_ms:.2f} ms over {BASELINE_REPEATS}")
    print(
        f"CM planning per cycle:      median {statistics.median(cm_ms):.2f} ms over "
        f"{len(cm_ms)} cycles of the paper's walk"
    )
    print(f"PM and predict agree within {agreement:.2e} rad")
    result = {
        "pm_cycle_ms_median": round(pm_ms, 5),
        "baseline_ms_median": round(base_ms, 3),
        "ratio": round(base_ms / pm_ms, 1),
        "cm_plan_cycle_ms_median": round(statistics.median(cm_ms), 3),
        "cm_over_pm": round(statistics.median(cm_ms) / pm_ms, 1),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
