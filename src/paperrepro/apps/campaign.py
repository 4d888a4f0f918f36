"""Many seeded walks: random start/goal pairs, walked in parallel worlds, summarised.

``python -m paperrepro.apps.campaign pairs=100 seed=123 [processes=2] [min_cm=20] [max_cm=100]
[KEY=VALUE ...]`` walks ``pairs`` seeded start/goal pairs (:mod:`paperrepro.experiments.pairs`:
start in [-1, 1]^2 m, any direction, min_cm to max_cm apart) with the conventional method,
prints one line per walk to stderr, and as the last stdout line one JSON object: statuses,
success count, centre-of-pressure check, D, tilt and planning time.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from paperrepro.apps.walk import WalkOptions, walk_once
from paperrepro.config import ConfigError, compose
from paperrepro.experiments.pairs import random_pairs


def _walk_pair(args: tuple[list[str], list[float], list[float]]) -> dict:
    overrides, start, goal = args
    cfg = compose(overrides)
    with tempfile.TemporaryDirectory(prefix="paperrepro-campaign-") as tmp:
        result = walk_once(WalkOptions("cm", tuple(start), tuple(goal), False), cfg, Path(tmp))
    return result.summary().to_dict()


def run_pairs(overrides: Sequence[str], pairs: np.ndarray, processes: int = 2) -> list[dict]:
    """Walk every pair in its own fresh world, ``processes`` at a time; summaries in order."""
    jobs = [(list(overrides), p[0].tolist(), p[1].tolist()) for p in pairs]
    if processes <= 1:
        return [_walk_pair(job) for job in jobs]
    with ProcessPoolExecutor(processes) as pool:
        return list(pool.map(_walk_pair, jobs))


def summarise(walks: list[dict]) -> dict:
    """Counts and medians over walk summaries."""
    statuses = Counter(w["status"] for w in walks)
    cop = [w["cop_inside_fraction"] for w in walks if w["cop_inside_fraction"] is not None]
    tilt = [
        max(abs(w[k]) for k in ("roll_min", "roll_max", "pitch_min", "pitch_max"))
        for w in walks
        if w["roll_min"] is not None
    ]
    plan = [w["plan_ms_median"] for w in walks if w["plan_ms_median"] is not None]
    physics = sum(w["physics_s"] for w in walks)
    return {
        "walks": len(walks),
        "statuses": dict(statuses),
        "reached": statuses.get("reached", 0),
        "cop_inside_fraction_min": min(cop) if cop else None,
        "cop_inside_fraction_mean": round(float(np.mean(cop)), 6) if cop else None,
        "D_m_median": round(float(np.median([w["D_m"] for w in walks])), 5),
        "tilt_max_rad": round(max(tilt), 5) if tilt else None,
        "plan_ms_per_cycle_median": round(float(np.median(plan)), 3) if plan else None,
        "physics_realtime_factor": (
            round(sum(w["sim_time_s"] for w in walks) / physics, 1) if physics else None
        ),
    }


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    own = {"pairs": 100, "seed": 123, "processes": 2, "min_cm": 20, "max_cm": 100}
    overrides = []
    for arg in args:
        key, _, value = arg.partition("=")
        if key in own:
            try:
                own[key] = int(value)
            except ValueError:
                print(f"campaign: {arg}: expected {key}=<integer>", file=sys.stderr)
                return 2
        else:
            overrides.append(arg)
    try:
        compose(overrides)  # fail here, once, rather than in every worker
    except ConfigError as exc:
        print(f"campaign: config error: {exc}", file=sys.stderr)
        return 2
    pairs = random_pairs(own["pairs"], own["seed"], own["min_cm"] / 100, own["max_cm"] / 100)
    walks = run_pairs(overrides, pairs, own["processes"])
    for k, w in enumerate(walks):
        print(
            f"{k:3d} {w['status']:10s} {w['start']} -> {w['goal']}: D {w['D_m']:.3f} m, "
            f"{w['cycles']} cycles, CoP inside {w['cop_inside_fraction']}"
            + ("" if w["status"] == "reached" else f" ({w['reason']})"),
            file=sys.stderr,
        )
    summary = {**own, **summarise(walks)}
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
