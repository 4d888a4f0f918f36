"""The default footstep MIQP of recorded cycles: exact enumeration against SCIP.

Records the cycles the conventional method plans in data-generation runs (PyBullet, the
default config), solves each cycle's MIQP by the planner's enumeration (with bounds) and by
SCIP (``planner.miqp.solver=scip``'s model), and prints per cycle both objectives, their
relative gap and assignments, then the medians and their ratio.

Last stdout line: JSON with ``cycles``, ``max_relative_gap``, ``same_assignment``,
``enumeration_ms_median``, ``scip_ms_median`` and ``ratio`` (SCIP over enumeration).

    python benchmarks/miqp_scip.py --runs 1 2 3 4 5 --cycles 20 [override ...]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from paperrepro.config import compose, walk_setup
from paperrepro.experiments.miqp_check import cross_check, record_cycles
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the config")
    args = parser.parse_args()
    cfg = compose(args.overrides)
    with tempfile.TemporaryDirectory() as tmp:
        urdf = Path(tmp) / "robot.urdf"
        write_urdf(cfg.robot, urdf)
        problems = record_cycles(walk_setup(cfg), cfg.datagen, args.runs, urdf)
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    planner = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity)
    checks = []
    for k, problem in enumerate(problems[: args.cycles]):
        check = cross_check(planner, problem)
        checks.append(check)
        print(
            f"cycle {k}: enumeration {check.enumeration_objective:.9g} "
            f"({check.enumeration_s * 1e3:.0f} ms, {check.enumeration_label}); SCIP "
            f"{check.scip_objective:.9g} ({check.scip_s * 1e3:.0f} ms, {check.scip_nodes} "
            f"nodes, {check.scip_label}); relative gap {check.relative_gap:.2e}",
            flush=True,
        )
    enum_ms = float(np.median([c.enumeration_s for c in checks]) * 1e3)
    scip_ms = float(np.median([c.scip_s for c in checks]) * 1e3)
    print(
        json.dumps(
            {
                "cycles": len(checks),
                "assignments": len(problems[0].assignments()),
                "max_relative_gap": max(c.relative_gap for c in checks),
                "same_assignment": sum(c.scip_label == c.enumeration_label for c in checks),
                "enumeration_ms_median": round(enum_ms, 1),
                "scip_ms_median": round(scip_ms, 1),
                "ratio": round(scip_ms / enum_ms, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
