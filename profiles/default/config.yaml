# Snakemake reads this workflow profile on every run from this checkout, unless it is given
# another (`--workflow-profile profiles/slurm`) or `--workflow-profile none`.
#
# Snakemake's limit on job starts (its default: 100 per 1 s) makes its scheduler look again at
# the waiting jobs every span, and every job that ends while others wait for a core starts one
# more such chain of looks, each a job selection that stats every waiting job's inputs. In a
# default run on two cores that cost Snakemake's own process about 70 s of CPU (job selection
# 57 s, the timers 11.5 s, of 109 s in all; py-spy, 630 s wall), taken from the jobs. With a
# span of 1000 s it cost 3 s, but Snakemake then waits for its last timers before it exits.
# No local run starts 100 jobs in 3 s, so a span of 3 s keeps the limit meaningless and cuts
# the looks to a third, for at most 3 s at exit (docs/decisions.md).
max-jobs-per-timespan: "300/3s"
