# The paper's outputs (Section 6): Tables 5-6, Figures 7-9, the PM walk's animation, and the
# reproduction report that puts every number of the paper beside ours.


rule tables:
    input:
        cm=rules.walk_cm_trials.output.walks,
        cm_scip=rules.walk_cm_scip_trials.output.walks,
        pm=pm_trials(PM_EPOCHS),
    output:
        table5=report(
            f"{OUT}/tables/table5.csv", category="Walking", caption="../report/table5.rst"
        ),
        table5_md=f"{OUT}/tables/table5.md",
        table6=report(
            f"{OUT}/tables/table6.csv", category="Walking", caption="../report/table6.rst"
        ),
        table6_md=f"{OUT}/tables/table6.md",
    log:
        f"{OUT}/logs/tables.log",
    benchmark:
        f"{OUT}/benchmarks/tables.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        code=code_hash("tables.py"),
    script:
        "../scripts/tables.py"


rule fig7_fig8:
    input:
        cm=rules.walk_cm_trials.output.walks,
        cm_scip=rules.walk_cm_scip_trials.output.walks,
        pm=all_pm_trials(),
    output:
        fig7=report(f"{OUT}/figures/fig7.png", category="Walking", caption="../report/fig7.rst"),
        fig8=report(f"{OUT}/figures/fig8.png", category="Walking", caption="../report/fig8.rst"),
    log:
        f"{OUT}/logs/fig7_fig8.log",
    benchmark:
        f"{OUT}/benchmarks/fig7_fig8.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        epochs=EPOCHS,
        dpi=CFG.report.dpi,
        code=code_hash("fig7_fig8.py"),
    script:
        "../scripts/fig7_fig8.py"


rule fig9:
    input:
        cm=rules.walk_cm_trials.output.walks[0],
        pm=pm_trials(PM_EPOCHS)[0],
    output:
        figure=report(f"{OUT}/figures/fig9.png", category="Walking", caption="../report/fig9.rst"),
    log:
        f"{OUT}/logs/fig9.log",
    benchmark:
        f"{OUT}/benchmarks/fig9.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        control_rate_hz=CFG.planner.gait.control_rate_hz,
        dpi=CFG.report.dpi,
        code=code_hash("fig9.py"),
    script:
        "../scripts/fig9.py"


rule gif:
    input:
        urdf=rules.robot.output.urdf,
        walk=pm_trials(PM_EPOCHS)[0],
    output:
        gif=report(f"{OUT}/figures/pm_walk.gif", category="Walking", caption="../report/gif.rst"),
    log:
        f"{OUT}/logs/gif.log",
    benchmark:
        f"{OUT}/benchmarks/gif.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,  # 10 s at most
    params:
        control_rate_hz=CFG.planner.gait.control_rate_hz,
        fps=CFG.report.gif_fps,
        width=CFG.report.gif_width,
        height=CFG.report.gif_height,
        code=code_hash("gif.py"),
    script:
        "../scripts/gif.py"


rule report:
    input:
        dataset=rules.clean_dataset.output.summary,
        metrics=expand(rules.gather_joint.output.metrics, joint=JOINTS, epochs=EPOCHS),
        cm=rules.walk_cm_trials.output.walks,
        cm_scip=rules.walk_cm_scip_trials.output.walks,
        pm=all_pm_trials(),
        heldout_cm=heldout("cm"),
        heldout_pm=heldout("pm"),
        table5=rules.tables.output.table5,
        table6=rules.tables.output.table6,
        figures=[
            rules.fig3.output.figure,
            rules.fig6.output.figure,
            rules.fig7_fig8.output.fig7,
            rules.fig7_fig8.output.fig8,
            rules.fig9.output.figure,
            rules.gif.output.gif,
        ],
    output:
        report=f"{OUT}/report.md",
    log:
        f"{OUT}/logs/report.log",
    benchmark:
        f"{OUT}/benchmarks/report.tsv"
    threads: 1
    resources:
        mem_mb=SMALL_MB,
        runtime=10,
    params:
        exp=CFG.exp,
        profile=CFG.profile,
        tolerance=CFG.report.relative_tolerance,
        epochs=EPOCHS,
        table5_epochs=PM_EPOCHS,
        # Relative to the working directory: the report links to it, and moving the checkout
        # (with its results) changes nothing.
        decisions=os.path.relpath(Path(workflow.basedir) / "docs" / "decisions.md"),
        code=code_hash("report.py"),
    script:
        "../scripts/report.py"
