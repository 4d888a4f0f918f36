"""Figures 7 and 8: PM's mean D and T against epochs, CM as the reference."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.report.figures import fig7_distance_vs_epochs, fig8_time_vs_epochs  # noqa: E402
from paperrepro.report.tables import (  # noqa: E402
    milestone_matrix,
    split_milestones,
    summary_values,
)
from paperrepro.sim.records import load_summaries  # noqa: E402

p = snakemake.params
cm = load_summaries(snakemake.input.cm)
per_milestone = split_milestones(load_summaries(snakemake.input.pm), len(p.epochs))
fig7_distance_vs_epochs(
    p.epochs,
    milestone_matrix(per_milestone, "D_m"),
    summary_values(cm, "D_m"),
    snakemake.output.fig7,
    p.dpi,
)
fig8_time_vs_epochs(
    p.epochs,
    milestone_matrix(per_milestone, "T_s"),
    milestone_matrix(per_milestone, "T_paced_s"),
    summary_values(cm, "T_s"),
    summary_values(cm, "T_paced_s"),
    snakemake.output.fig8,
    p.dpi,
    cm_scip_paced_s=summary_values(load_summaries(snakemake.input.cm_scip), "T_paced_s"),
)
