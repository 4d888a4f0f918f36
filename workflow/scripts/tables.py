"""Tables 5 and 6 from the trial walks (tables/table5.csv, table6.csv, and Markdown)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.report.tables import (  # noqa: E402
    table5,
    table5_markdown,
    table6,
    table6_markdown,
    write_table,
)
from paperrepro.sim.records import load_summaries  # noqa: E402

cm, pm = load_summaries(snakemake.input.cm), load_summaries(snakemake.input.pm)
cm_scip = load_summaries(snakemake.input.cm_scip)
out = snakemake.output
t5, t6 = table5(cm, pm, cm_scip), table6(pm)
write_table(t5, out.table5, table5_markdown(t5), out.table5_md)
write_table(t6, out.table6, table6_markdown(t6), out.table6_md)
