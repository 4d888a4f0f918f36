# Walking evaluations (Section 6): seeded trials of CM and of PM at every epoch milestone,
# and the held-out pairs. One job per group of walks; each walk runs in a fresh world.
# PM walks take the trained models as inputs: a changed or missing model reruns them.
rule walk_cm_trials:
    input:
        urdf=rules.robot.output.urdf,
    output:
        walks=expand(f"{OUT}/walks/cm/trial{{trial}}.npz", trial=TRIALS),
    log:
        f"{OUT}/logs/walks/cm_trials.log",
    benchmark:
        f"{OUT}/benchmarks/walks/cm_trials.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,  # 117 MB
        runtime=10 + len(TRIALS),  # 1-2 s a walk measured
    params:
        **WALK_PARAMS,
        method="cm",
        walk_set="trials",
        epochs=None,
        code=code_hash("walks.py"),
    script:
        "../scripts/walks.py"


rule walk_cm_scip_trials:
    input:
        urdf=rules.robot.output.urdf,
    output:
        walks=expand(f"{OUT}/walks/cm_scip/trial{{trial}}.npz", trial=SCIP_TRIALS),
    log:
        f"{OUT}/logs/walks/cm_scip_trials.log",
    benchmark:
        f"{OUT}/benchmarks/walks/cm_scip_trials.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,  # SCIP's child process: 80 MB beside the walk's 117 MB
        runtime=10 + 10 * len(SCIP_TRIALS),  # 15-60 s a cycle, 3-4 cycles a walk
    params:
        **SCIP_WALK_PARAMS,
        method="cm",
        walk_set="trials",
        epochs=None,
        code=code_hash("walks.py"),
    script:
        "../scripts/walks.py"


rule walk_pm_trials:
    input:
        urdf=rules.robot.output.urdf,
        metrics=lambda wildcards: joint_metrics(wildcards.epochs),
        models=lambda wildcards: joint_folds(wildcards.epochs),
    output:
        walks=expand(
            f"{OUT}/walks/pm/epochs{{epochs}}/trial{{trial}}.npz",
            trial=TRIALS,
            allow_missing=True,
        ),
    log:
        f"{OUT}/logs/walks/pm_epochs{{epochs}}_trials.log",
    benchmark:
        f"{OUT}/benchmarks/walks/pm_epochs{{epochs}}_trials.tsv"
    threads: 1
    resources:
        mem_mb=2000,  # 1.02 GB measured
        runtime=10 + len(TRIALS),
    params:
        **WALK_PARAMS,
        method="pm",
        walk_set="trials",
        epochs=lambda wildcards: int(wildcards.epochs),
        code=code_hash("walks.py"),
    script:
        "../scripts/walks.py"


rule walk_heldout:
    input:
        urdf=rules.robot.output.urdf,
        metrics=lambda wildcards: joint_metrics(PM_EPOCHS) if wildcards.method == "pm" else [],
        models=lambda wildcards: joint_folds(PM_EPOCHS) if wildcards.method == "pm" else [],
    output:
        walks=expand(
            f"{OUT}/walks/heldout/{{method}}/pair{{pair}}.npz",
            pair=HELDOUT,
            allow_missing=True,
        ),
    log:
        f"{OUT}/logs/walks/heldout_{{method}}.log",
    benchmark:
        f"{OUT}/benchmarks/walks/heldout_{{method}}.tsv"
    threads: 1
    resources:
        mem_mb=2000,  # 1.02 GB measured (PM)
        runtime=10 + len(HELDOUT),  # 40 s for 20 pairs at most
    params:
        **WALK_PARAMS,
        method=lambda wildcards: wildcards.method,
        walk_set="heldout",
        epochs=lambda wildcards: PM_EPOCHS if wildcards.method == "pm" else None,
        code=code_hash("walks.py"),
    script:
        "../scripts/walks.py"
