"""The reproduction report (results/{exp}/report.md): the paper's numbers beside ours."""

import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.io import source_commit  # noqa: E402
from paperrepro.report.report import FigureLinks, ReportInputs, build_report, write_report  # noqa: E402
from paperrepro.report.tables import (  # noqa: E402
    rmse_by_milestone,
    split_milestones,
    table5,
    table6,
)
from paperrepro.sim.records import load_summaries  # noqa: E402

p, i = snakemake.params, snakemake.input
here = Path(snakemake.output.report).parent


def link(path: str) -> str:
    return os.path.relpath(path, here)


epochs = list(p.epochs)
metrics = [json.loads(Path(m).read_text()) for m in i.metrics]
cm = load_summaries(i.cm)
pm_walks = split_milestones(load_summaries(i.pm), len(epochs))
table5_pm = pm_walks[epochs.index(p.table5_epochs)]
inputs = ReportInputs(
    exp=p.exp,
    profile=p.profile,
    relative_tolerance=p.tolerance,
    dataset=json.loads(Path(i.dataset).read_text()),
    epochs=epochs,
    rmse=rmse_by_milestone(metrics, len(epochs)),
    table5=table5(cm, table5_pm, load_summaries(i.cm_scip)),
    table6=table6(table5_pm),
    pm_walks=pm_walks,
    cm_walks=cm,
    heldout_cm=load_summaries(i.heldout_cm),
    heldout_pm=load_summaries(i.heldout_pm),
    table5_epochs=p.table5_epochs,
    figures=FigureLinks(*[link(f) for f in i.figures]),
    decisions_link=link(p.decisions),
    # The checkout this job ran in (not a param: a new commit alone reruns nothing).
    source=source_commit(snakemake.scriptdir),
)
write_report(snakemake.output.report, build_report(inputs))
