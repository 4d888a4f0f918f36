"""Many seeded walks: random start/goal pairs, walked in parallel worlds, summarised.

``paperrepro campaign pairs=100 seed=123 [processes=2] [min_distance=0.2] [max_distance=1.0]
[KEY=VALUE ...]`` walks ``pairs`` seeded start/goal pairs (:mod:`paperrepro.experiments.pairs`:
start in [-1, 1]^2 m, any direction, min_distance to max_distance m apart) with the
conventional method, logs one line per walk to stderr, and prints as the last stdout line one
JSON object: the options, statuses, success count, centre-of-pressure check, D, tilt and
planning time. Every other argument is a Hydra override of the experiment's config.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator
from pydantic.dataclasses import dataclass

from paperrepro.apps.options import help_asked, parse, refuse, usage
from paperrepro.apps.walk import WalkOptions, walk_once
from paperrepro.config import SCHEMA, ConfigError, Integer, Number, Seed, compose
from paperrepro.experiments.pairs import random_pairs
from paperrepro.io import log_to_stderr

log = logging.getLogger(__name__)


@dataclass(frozen=True, config=SCHEMA)
class CampaignOptions:
    """This command's own options, checked like the config (one-line errors)."""

    pairs: Integer = Field(default=100, ge=1, le=100000, description="start/goal pairs to walk")
    seed: Seed = Field(default=123, description="seed of the pair stream")
    processes: Integer = Field(default=2, ge=1, le=256, description="worlds walking at once")
    min_distance: Number = Field(
        default=0.2, ge=0.0, le=10.0, description="smallest start-goal distance (m)"
    )
    max_distance: Number = Field(
        default=1.0, ge=0.0, le=10.0, description="largest start-goal distance (m)"
    )

    @model_validator(mode="after")
    def _ordered(self) -> CampaignOptions:
        if self.min_distance > self.max_distance:
            raise ConfigError(  # build() unwraps it from pydantic's error
                f"min_distance={self.min_distance}: expected at most "
                f"max_distance={self.max_distance}"
            )
        return self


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


def main(argv: Sequence[str] | None = None, prog: str = "paperrepro campaign") -> int:
    """``paperrepro campaign``; ``prog`` names the command in its error line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if help_asked(args):
        print(usage(__doc__, CampaignOptions))
        return 0
    # One line per walk, not per cycle: the walker's lines stay out (in the workers too).
    log_to_stderr(quiet=("paperrepro.sim.walker",))
    try:
        # Composed here, once, so a bad override fails before any worker starts.
        options, _, overrides = parse(args, CampaignOptions, lambda cfg: {})
    except ConfigError as exc:
        return refuse(prog, exc)
    pairs = random_pairs(options.pairs, options.seed, options.min_distance, options.max_distance)
    walks = run_pairs(overrides, pairs, options.processes)
    for k, w in enumerate(walks):
        why = "" if w["status"] == "reached" else f" ({w['reason']})"
        log.info(
            "%3d %-10s %s -> %s: D %.3f m, %s cycles, CoP inside %s%s",
            k,
            w["status"],
            w["start"],
            w["goal"],
            w["D_m"],
            w["cycles"],
            w["cop_inside_fraction"],
            why,
        )
    print(json.dumps({**dataclasses.asdict(options), **summarise(walks)}))
    return 0
