# Data generation (Algorithm 1): the runs in slices of datagen.runs_per_job, one job (one
# process) per slice, then the cleaning of all runs into cycles.
from paperrepro.experiments.datagen import run_chunks
from paperrepro.paper import SAMPLES_PER_ITERATION

RUN_FILE = f"{OUT}/runs/{{run}}.npz"

# A process per run paid about 0.6 s of process start and imports (Snakemake's script
# preamble, numpy, scipy, qpsolvers, Hydra) for 1-2 s of walking on a quiet machine: a slice
# pays it once. Each run is walked in a fresh world and written atomically as soon as it is
# done; what a run computes does not depend on the runs walked before it in the process
# (tests/experiments/test_datagen.py). Snakemake removes a job's outputs before the job
# starts, so an interrupted slice is walked again whole.
for chunk in run_chunks(CFG.datagen.runs, CFG.datagen.runs_per_job):
    span = f"{chunk.start}-{chunk.stop - 1}"

    rule:
        name:
            f"generate_runs_{chunk.start}_{chunk.stop - 1}"
        input:
            urdf=rules.robot.output.urdf,
        output:
            runs=expand(RUN_FILE, run=chunk),
        log:
            f"{OUT}/logs/runs/{span}.log",
        benchmark:
            f"{OUT}/benchmarks/runs/{span}.tsv"
        threads: 1
        resources:
            mem_mb=SMALL_MB,  # 117 MB measured for a run
            runtime=10,  # a run: 1.7 s median quiet, 39 s at most under load; a slice of 10
        params:
            setup=to_dict(walk_setup(CFG)),
            # Run r depends neither on how many runs there are nor on how they are sliced:
            # changing datagen.runs or runs_per_job reruns no run already made (the one slice
            # whose files change is walked again whole).
            datagen={
                k: v for k, v in to_dict(CFG.datagen).items() if k not in {"runs", "runs_per_job"}
            },
            code=code_hash("generate_runs.py"),
        script:
            "../scripts/generate_runs.py"


rule clean_dataset:
    input:
        runs=expand(RUN_FILE, run=range(CFG.datagen.runs)),
    output:
        cycles=f"{OUT}/dataset/cycles.npz",
        summary=f"{OUT}/dataset/summary.json",
    log:
        f"{OUT}/logs/clean_dataset.log",
    benchmark:
        f"{OUT}/benchmarks/clean_dataset.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,  # 243 MB for 200 runs
        runtime=10,
    params:
        code=code_hash("clean_dataset.py"),
    script:
        "../scripts/clean_dataset.py"


rule fig3:
    input:
        run=expand(RUN_FILE, run=0)[0],
    output:
        figure=report(f"{OUT}/figures/fig3.png", category="Dataset", caption="../report/fig3.rst"),
    log:
        f"{OUT}/logs/fig3.log",
    benchmark:
        f"{OUT}/benchmarks/fig3.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        control_rate_hz=CFG.planner.gait.control_rate_hz,
        samples_per_cycle=N_LEGS * SAMPLES_PER_ITERATION,  # a step per leg
        dpi=CFG.report.dpi,
        code=code_hash("fig3.py"),
    script:
        "../scripts/fig3.py"
