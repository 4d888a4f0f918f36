# Walking evaluations (Section 6): seeded trials of CM and of PM at every epoch milestone,
# and the held-out pairs. One job per group of walks; each walk runs in a fresh world.
rule walk_cm_trials:
    input:
        urdf=rules.robot.output.urdf,
    output:
        walks=cm_trials(),
    params:
        **WALK_PARAMS,
        method="cm",
        walk_set="trials",
        epochs=None,
    log:
        f"{OUT}/logs/walks/cm_trials.log",
    benchmark:
        f"{OUT}/benchmarks/walks/cm_trials.tsv"
    threads: 1
    script:
        "../scripts/walks.py"


rule walk_pm_trials:
    input:
        urdf=rules.robot.output.urdf,
        models=lambda wildcards: joint_models(wildcards.epochs),
    output:
        walks=pm_trials("{epochs}"),
    params:
        **WALK_PARAMS,
        method="pm",
        walk_set="trials",
        epochs=lambda wildcards: int(wildcards.epochs),
        models=f"{OUT}/models",
    log:
        f"{OUT}/logs/walks/pm_epochs{{epochs}}_trials.log",
    benchmark:
        f"{OUT}/benchmarks/walks/pm_epochs{{epochs}}_trials.tsv"
    wildcard_constraints:
        epochs=r"\d+",
    threads: 1
    script:
        "../scripts/walks.py"


rule walk_heldout:
    input:
        urdf=rules.robot.output.urdf,
        models=lambda wildcards: joint_models(PM_EPOCHS) if wildcards.method == "pm" else [],
    output:
        walks=heldout("{method}"),
    params:
        **WALK_PARAMS,
        method=lambda wildcards: wildcards.method,
        walk_set="heldout",
        epochs=lambda wildcards: PM_EPOCHS if wildcards.method == "pm" else None,
        models=f"{OUT}/models",
    log:
        f"{OUT}/logs/walks/heldout_{{method}}.log",
    benchmark:
        f"{OUT}/benchmarks/walks/heldout_{{method}}.tsv"
    wildcard_constraints:
        method="cm|pm",
    threads: 1
    script:
        "../scripts/walks.py"
