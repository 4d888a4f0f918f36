# Training (Section 5.3): one job per joint and epoch milestone; milestone E resumes from the
# state saved at the previous milestone, so the sweep costs one run to the largest E.
MODEL_DIR = f"{OUT}/models/joint{{joint}}/epochs{{epochs}}"


rule train_joint:
    input:
        dataset=rules.clean_dataset.output.cycles,
        previous=previous_state,
    output:
        metrics=f"{MODEL_DIR}/metrics.json",
        state=f"{MODEL_DIR}/state.npz",
        loss=f"{MODEL_DIR}/loss.csv",
    params:
        train=to_dict(CFG.train),
        out_dir=MODEL_DIR,
    log:
        f"{OUT}/logs/train/joint{{joint}}_epochs{{epochs}}.log",
    benchmark:
        f"{OUT}/benchmarks/train/joint{{joint}}_epochs{{epochs}}.tsv"
    wildcard_constraints:
        joint=r"\d+",
        epochs=r"\d+",
    threads: 1
    script:
        "../scripts/train_joint.py"


rule fig6:
    input:
        metrics=expand(rules.train_joint.output.metrics, joint=JOINTS, epochs=EPOCHS),
    output:
        figure=report(f"{OUT}/figures/fig6.png", category="Training", caption="../report/fig6.rst"),
    params:
        epochs=EPOCHS,
        dpi=CFG.report.dpi,
    log:
        f"{OUT}/logs/fig6.log",
    script:
        "../scripts/fig6.py"
