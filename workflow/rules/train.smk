# Training (Section 5.3): one job per joint and epoch milestone; milestone E resumes from the
# state saved at the previous milestone, so the sweep costs one run to the largest E.


rule train_joint:
    input:
        dataset=rules.clean_dataset.output.cycles,
        previous=previous_state,
    output:
        **FINAL_OUTPUTS,
        # metrics.json is written last: it marks the milestone complete.
        folds=expand(f"{MODEL_DIR}/fold{{fold}}.keras", fold=FOLDS, allow_missing=True),
        metrics=f"{MODEL_DIR}/metrics.json",
        state=f"{MODEL_DIR}/state.npz",
        loss=f"{MODEL_DIR}/loss.csv",
        # train.final_model: the model fitted on every cycle after the folds.
    log:
        f"{OUT}/logs/train/joint{{joint}}_epochs{{epochs}}.log",
    benchmark:
        f"{OUT}/benchmarks/train/joint{{joint}}_epochs{{epochs}}.tsv"
    threads: 1
    resources:
        mem_mb=train_mem_mb,
        runtime=train_runtime,
    params:
        train=to_dict(CFG.train),
        code=code_hash("train_joint.py"),
    script:
        "../scripts/train_joint.py"


rule fig6:
    input:
        metrics=expand(rules.train_joint.output.metrics, joint=JOINTS, epochs=EPOCHS),
    output:
        figure=report(f"{OUT}/figures/fig6.png", category="Training", caption="../report/fig6.rst"),
    log:
        f"{OUT}/logs/fig6.log",
    benchmark:
        f"{OUT}/benchmarks/fig6.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        epochs=EPOCHS,
        dpi=CFG.report.dpi,
        code=code_hash("fig6.py"),
    script:
        "../scripts/fig6.py"
