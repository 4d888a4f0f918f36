# Training (Section 5.3): one job per joint, epoch milestone and chunk of the joint's folds
# (train.folds_per_job; by default one chunk of all of them). Milestone E resumes each chunk
# from its state saved at the previous milestone, so the sweep costs one run to the largest
# E; a small job per joint and milestone then gathers the chunks' records into the metrics
# and loss history that Fig. 6 and the report read. No weight depends on the chunking. The
# folds' rows are made once (rule folds), so that no training job imports scikit-learn.
rule folds:
    input:
        dataset=rules.clean_dataset.output.cycles,
    output:
        folds=f"{OUT}/models/folds.npz",
    log:
        f"{OUT}/logs/train/folds.log",
    benchmark:
        f"{OUT}/benchmarks/train/folds.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        # Only what the rows depend on: another milestone or seed must not remake them.
        split={k: TRAIN_PARAMS[k] for k in ("n_splits", "n_repeats", "random_state")},
        code=code_hash("folds.py"),
    script:
        "../scripts/folds.py"


for chunk in CHUNKS:
    span = chunk_name(chunk)

    rule:
        name:
            train_rule(chunk)
        input:
            dataset=rules.clean_dataset.output.cycles,
            folds=rules.folds.output.folds,
            previous=previous_state(f"{chunk_dir(chunk)}/state.npz"),
        output:
            folds=expand(FOLD_FILE, fold=chunk, allow_missing=True),
            state=f"{chunk_dir(chunk)}/state.npz",
            # metrics.json is written last: it marks the job complete.
            metrics=f"{chunk_dir(chunk)}/metrics.json",
        log:
            f"{OUT}/logs/train/joint{{joint}}_epochs{{epochs}}_{span}.log",
        benchmark:
            f"{OUT}/benchmarks/train/joint{{joint}}_epochs{{epochs}}_{span}.tsv"
        priority: epochs_left
        threads: 1
        resources:
            mem_mb=train_mem_mb(len(chunk)),
            runtime=train_runtime(len(chunk)),
        params:
            train=TRAIN_PARAMS,
            folds=[chunk.start, chunk.stop],
            code=code_hash("train_joint.py"),
        script:
            "../scripts/train_joint.py"


if CFG.train.final_model:

    rule train_final:
        input:
            dataset=rules.clean_dataset.output.cycles,
            previous=previous_state(FINAL_FILES["final_state"]),
        output:
            **FINAL_FILES,
        log:
            f"{OUT}/logs/train/joint{{joint}}_epochs{{epochs}}_final.log",
        benchmark:
            f"{OUT}/benchmarks/train/joint{{joint}}_epochs{{epochs}}_final.tsv"
        priority: epochs_left
        threads: 1
        resources:
            mem_mb=train_mem_mb(1),
            runtime=train_runtime(4),  # a member of 4/3 a fold's steps, alone: below 4 folds
        params:
            train=TRAIN_PARAMS,
            code=code_hash("train_final.py"),
        script:
            "../scripts/train_final.py"


rule gather_joint:
    input:
        metrics=[f"{chunk_dir(chunk)}/metrics.json" for chunk in CHUNKS],
        states=[f"{chunk_dir(chunk)}/state.npz" for chunk in CHUNKS],
        final=[FINAL_FILES["record"]] if CFG.train.final_model else [],
    output:
        metrics=f"{MODEL_DIR}/metrics.json",
        loss=f"{MODEL_DIR}/loss.csv",
    log:
        f"{OUT}/logs/train/joint{{joint}}_epochs{{epochs}}_gather.log",
    benchmark:
        f"{OUT}/benchmarks/train/joint{{joint}}_epochs{{epochs}}_gather.tsv"
    localrule: True
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        code=code_hash("gather_joint.py"),
    script:
        "../scripts/gather_joint.py"


rule fig6:
    input:
        metrics=expand(rules.gather_joint.output.metrics, joint=JOINTS, epochs=EPOCHS),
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
