# paperrepro: the paper's pipeline, from robot to report (docs: README.md, docs/).
# `snakemake -c2 all` runs the default profile; `--config profile=paper` the paper's protocol;
# `--config overrides="KEY=VALUE ..."` carries any Hydra override.
from snakemake.utils import min_version

min_version("9.0")


include: "workflow/rules/common.smk"
include: "workflow/rules/robot.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/walk.smk"
include: "workflow/rules/report.smk"


# Every output of the experiment is a target, intermediate ones too: a deleted run, model or
# walk is regenerated (Snakemake does not rebuild a missing file that no target needs).
rule all:
    default_target: True
    input:
        config=rules.resolved_config.output.config,
        urdf=rules.robot.output.urdf,
        runs=rules.clean_dataset.input.runs,
        dataset=rules.clean_dataset.output,
        fig3=rules.fig3.output.figure,
        models=all_models,
        fig6=rules.fig6.output.figure,
        walks_cm=rules.walk_cm_trials.output.walks,
        walks_pm=all_pm_trials(),
        heldout=[heldout("cm"), heldout("pm")],
        tables=rules.tables.output,
        figures=rules.fig7_fig8.output,
        fig9=rules.fig9.output.figure,
        gif=rules.gif.output.gif,
        report=rules.report.output.report,
