"""Animate one PM walk, rendered headless (figures/pm_walk.gif)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.report.animation import walk_gif  # noqa: E402
from paperrepro.sim.records import WalkRecord  # noqa: E402

p = snakemake.params
frames = walk_gif(
    snakemake.input.urdf,
    WalkRecord.from_npz(snakemake.input.walk),
    p.control_rate_hz,
    snakemake.output.gif,
    fps=p.fps,
    width=p.width,
    height=p.height,
)
print(f"{frames} frames at {p.fps} fps", file=sys.stderr)
