# Data generation (Algorithm 1): one job per run, then the cleaning of all runs into cycles.
from paperrepro.paper import SAMPLES_PER_ITERATION


rule generate_run:
    input:
        urdf=rules.robot.output.urdf,
    output:
        run=f"{OUT}/runs/{{run}}.npz",
    log:
        f"{OUT}/logs/runs/{{run}}.log",
    benchmark:
        f"{OUT}/benchmarks/runs/{{run}}.tsv"
    threads: 1
    params:
        setup=to_dict(walk_setup(CFG)),
        # Run r does not depend on how many runs there are: changing datagen.runs adds or
        # removes runs and reruns none of the others.
        datagen={k: v for k, v in to_dict(CFG.datagen).items() if k != "runs"},
        code=code_hash("generate_run.py"),
    script:
        "../scripts/generate_run.py"


rule clean_dataset:
    input:
        runs=expand(rules.generate_run.output.run, run=range(CFG.datagen.runs)),
    output:
        cycles=f"{OUT}/dataset/cycles.npz",
        summary=f"{OUT}/dataset/summary.json",
    log:
        f"{OUT}/logs/clean_dataset.log",
    benchmark:
        f"{OUT}/benchmarks/clean_dataset.tsv"
    params:
        code=code_hash("clean_dataset.py"),
    script:
        "../scripts/clean_dataset.py"


rule fig3:
    input:
        run=expand(rules.generate_run.output.run, run=0)[0],
    output:
        figure=report(f"{OUT}/figures/fig3.png", category="Dataset", caption="../report/fig3.rst"),
    log:
        f"{OUT}/logs/fig3.log",
    benchmark:
        f"{OUT}/benchmarks/fig3.tsv"
    params:
        control_rate_hz=CFG.planner.gait.control_rate_hz,
        samples_per_cycle=N_LEGS * SAMPLES_PER_ITERATION,  # a step per leg
        dpi=CFG.report.dpi,
        code=code_hash("fig3.py"),
    script:
        "../scripts/fig3.py"
